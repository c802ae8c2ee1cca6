"""One grid cell seen through the drone camera, the same way for the sweep, the evaluator and the env.

    from pipelines.face.cells import observe_cell
    cell = observe_cell(observer, scene, human, config.face, embed=True, projected=False)
    cell.matched(gallery, human.human_id)        # the gallery match of a detected, embedded view
    cell.detected, cell.crops, cell.match        # crops: face.jpg / depth.png bytes (or None)

The sweep embeds a scene's faces in one batch: it asks for `embed=False`, collects
`cell.chip`, embeds them together and hands each cell its vector with `cell.embedded(v)`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from pipelines.assets.humans import Human
from pipelines.face.gallery import Gallery, Match
from pipelines.face.observe import Observer, View, encode_crops, projected_crops
from pipelines.sections import FaceSection
from pipelines.sim.scene import Scene


@dataclass
class CellView:
    view: View  # without its frame (the pixels are in `crops`)
    crops: tuple[bytes, bytes] | None  # detected: the stored crops; undetected: at the projected face box, when asked
    chip: np.ndarray | None = None  # the aligned embedding chip of a detected view not embedded yet
    match: Match | None = None

    @property
    def detected(self) -> bool:
        return self.view.detection is not None

    def embedded(self, vector: np.ndarray) -> "CellView":
        self.view.embedding, self.chip = vector, None
        return self

    def pipeline_outputs(self) -> dict:
        """What the face pipeline itself says about a matched view, as the scores table's columns (schemas.inputs.
        CELL_FEATURES, all but `detected`): the chosen detection's confidence and box, the nearest gallery
        embedding's distance and score. Empty without a match. The sweep's rows and the live views both read it."""
        if self.match is None:
            return {}
        x0, y0, x1, y1 = self.view.detection.box
        return {"det_confidence": float(self.view.detection.confidence), "box_x0": x0, "box_y0": y0, "box_x1": x1, "box_y1": y1,
                "score": self.match.score, "distance": self.match.distance}

    def matched(self, gallery: Gallery, human_id: int) -> "CellView":
        if self.view.embedding is not None:
            self.match = gallery.match(self.view.embedding, human_id)
        return self


def observe_cell(observer: Observer, scene: Scene, human: Human, face: FaceSection, embed: bool = True,
                 projected: bool = False, keep_frame: bool = False) -> CellView:
    """Render, detect and (with `embed`) embed the current view; crop a detected face, and with `projected`
    an undetected one at its projected box. Chip and encode times go to the view's timings. The rendered
    frame is dropped unless `keep_frame` (a Rerun recording logs it)."""
    view = observer.look(scene, human, embed=embed, depth_always=projected)
    chip = crops = None
    if view.detection is not None:
        if not embed:
            start = time.perf_counter()
            chip = observer.chip(view)
            view.timings["embed"] = view.timings.get("embed", 0.0) + time.perf_counter() - start
        start = time.perf_counter()
        crops = encode_crops(view, face)
        view.timings["encode"] = view.timings.get("encode", 0.0) + time.perf_counter() - start
    elif projected:  # where the face projects; None when it is off the frame
        start = time.perf_counter()
        crops = projected_crops(observer, scene, human, view, face)
        view.timings["encode"] = view.timings.get("encode", 0.0) + time.perf_counter() - start
    return CellView(view if keep_frame else replace(view, frame=None), crops, chip)
