"""Draw only the triangles a sweep's face windows can see: per scene, before its meshes are uploaded.

    from pipelines.sim.culling import ViewRegion, cull_outside
    region = ViewRegion.for_grid(human.face_center, human.face_height, config.grid, config.camera)
    kept, total = cull_outside(scene, region, groups=(GROUP_HUMAN,))

With `grid.aim = "straight"` every cell's camera has the same orientation and sits in one plane
at `grid.distance` in front of the face; its render window is a square around the projected face
centre whose size is fixed at the face's depth. So every pixel ray of every cell crosses the face
plane inside one square S (half-size `a`) around the face centre, and the union of the cells'
window frusta at depth d in front of the grid plane is a square of half-size
`max(g + (a - g) d / D, (a + g) d / D - g)` per axis (g: the grid's half extent, D: the face's
depth). That is the union of two convex pyramids; a triangle lying wholly outside one face of each
cannot reach any window pixel and is left out of the drawn meshes (conservative: some kept
triangles are not seen either).

The mesh vertices are untouched (MuJoCo's compiled frames): the kept faces are moved to the front
of each mesh's face list, in their order, and the mesh's face count is lowered. The window pixels
are those of the whole mesh but for rasteriser cracks: on the default config 2 of 6,400 cells had
one pixel other (a gap between two kept triangles showing the sky before, skin after), which moved
one detection's confidence by 0.008. So culling is opt-in (`camera.cull = true`, another version
id). Keeping every face but collapsing the culled ones to points kept every pixel, but saved
almost nothing: the vertex work is what costs.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pipelines.sections import CameraSection, GridSection
from pipelines.sim.grid import FORWARD, RIGHT, UP
from pipelines.sim.scene import focal_length

# Pixels added to the window's half-size: its corners are rounded outwards to even pixels (+2)
# and a triangle's edge pixels are sampled at their centres; 4 is a safe bound for both.
MARGIN_PIXELS = 4.0


@dataclass(frozen=True)
class ViewRegion:
    """The union of a straight grid's window frusta (see the module docstring)."""

    center: np.ndarray  # (3,) the face centre, world
    depth: float  # D: grid plane to face plane, along the view direction (m)
    grid_half: tuple[float, float]  # g per axis (right, up): the outermost cell centres' offsets (m)
    window_half: float  # a: the window's half-size at the face's depth (m), margin included

    @classmethod
    def for_grid(cls, face_center: np.ndarray, face_height: float, grid: GridSection, camera: CameraSection) -> "ViewRegion | None":
        """The region of a sweep over `grid` drawing `camera.window_scale` windows; None where it cannot be
        bounded this way (re-aimed cameras, full-frame renders)."""
        if grid.aim != "straight" or camera.window != "face":
            return None
        focal = focal_length(camera.fovy, camera.height)
        half_pixels = 0.5 * camera.window_scale * face_height * focal / grid.distance + MARGIN_PIXELS
        grid_half = ((grid.cols - 1) / 2.0 * grid.spacing, (grid.rows - 1) / 2.0 * grid.spacing)
        return cls(np.asarray(face_center, np.float64), float(grid.distance), grid_half, float(half_pixels * grid.distance / focal))

    def outside(self, points: np.ndarray, faces: np.ndarray) -> np.ndarray:
        """(F,) bool: the triangles `faces` (indices into `points`, world (N, 3)) that no window pixel can see."""
        rel = points - self.center
        d = self.depth + rel @ FORWARD  # depth in front of the grid plane (the cameras look along FORWARD)
        lateral = (rel @ RIGHT, rel @ UP)
        culled = np.ones(len(faces), bool)
        for piece in (0, 1):  # the two convex pyramids whose union is the region
            out = np.zeros(len(faces), bool)
            for offset, g in zip(lateral, self.grid_half):
                radius = g + (self.window_half - g) * d / self.depth if piece == 0 else (self.window_half + g) * d / self.depth - g
                for side in (offset - radius, -offset - radius):  # > 0: beyond that face of the pyramid
                    out |= (side[faces] > 0).all(axis=1)
            culled &= out
        return culled


def cull_outside(scene, region: ViewRegion, groups: tuple[int, ...]) -> tuple[int, int]:
    """Leave out of `scene`'s mesh geoms in `groups` the triangles outside `region`; call before the scene
    is uploaded (Renderer.bind). Returns (triangles kept, triangles before)."""
    model, data = scene.model, scene.data
    kept_total = before = 0
    for geom in range(model.ngeom):
        if model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_MESH or model.geom_group[geom] not in groups:
            continue
        mesh = int(model.geom_dataid[geom])
        start, count = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
        vert_start, vert_count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        local = model.mesh_vert[vert_start:vert_start + vert_count].astype(np.float64)
        world = local @ data.geom_xmat[geom].reshape(3, 3).T + data.geom_xpos[geom]
        faces = slice(start, start + count)
        keep = ~region.outside(world, model.mesh_face[faces])
        order = np.concatenate([np.flatnonzero(keep), np.flatnonzero(~keep)])
        for array in (model.mesh_face, model.mesh_facenormal, model.mesh_facetexcoord):
            if len(array):
                array[faces] = array[faces][order]
        model.mesh_facenum[mesh] = int(keep.sum())
        kept_total, before = kept_total + int(keep.sum()), before + count
    return kept_total, before
