/* activeface explorer: sortable, filterable tables and step scrubbers for pages opened from the file system.
   No server, no network: each page embeds its data as JSON (<script type="application/json">) beside the element
   that shows it. The state of every control is kept in the URL's fragment, so a filtered view is a link.

   <div data-explorer="table">  {columns: [{key, label, type: "text"|"number", filter: "select"|"range"|"", digits}],
                                 rows: [[value, ...]], links: {key: [href|null per row]}, sort: "key" | "-key"}
   <div data-explorer="lost">   {policies: [name], episodes: [n], finals: {policy: [final per episode]},
                                 links: [href|null per episode], a: name, b: name}
   <div data-explorer="scrubber"> {steps: n, policies: [{name, frames, faces, depths, score, detected, moves, pos}],
                                 landscape: {image, cols, rows} | null, axes: [x label, y label]}
*/
(function () {
  "use strict";

  var state = new URLSearchParams(location.hash.slice(1));

  function saveState() {
    var text = state.toString();
    location.replace("#" + text);  // a fragment change: no reload, no history entry
  }

  function setState(key, value) {
    if (value === "" || value === null || value === undefined) state.delete(key); else state.set(key, value);
    saveState();
  }

  function esc(text) {
    return String(text).replace(/[&<>"']/g, function (c) {
      return {"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;"}[c];
    });
  }

  function spec(root) {
    return JSON.parse(root.querySelector('script[type="application/json"]').textContent);
  }

  function el(tag, attrs, text) {
    var node = document.createElement(tag);
    Object.keys(attrs || {}).forEach(function (k) { node.setAttribute(k, attrs[k]); });
    if (text !== undefined) node.textContent = text;
    return node;
  }

  function show(value, column) {
    if (value === null || value === undefined) return "-";
    if (column.type === "number" && typeof value === "number") {
      return column.digits === undefined ? String(value) : value.toFixed(column.digits);
    }
    return String(value);
  }

  function compare(a, b) {  // numbers as numbers, text as text, missing values last
    var missingA = a === null || a === undefined, missingB = b === null || b === undefined;
    if (missingA || missingB) return missingA === missingB ? 0 : (missingA ? 1 : -1);
    if (typeof a === "number" && typeof b === "number") return a - b;
    return String(a).localeCompare(String(b), undefined, {numeric: true});
  }

  /* ---- a sortable, filterable table ---- */
  function explorerTable(root) {
    var data = spec(root), columns = data.columns, rows = data.rows, links = data.links || {};
    var prefix = root.id ? root.id + "." : "";
    var bar = el("div", {"class": "filters"});
    var search = el("input", {type: "search", placeholder: "text in any column", "data-filter": "q", size: "24"});
    search.value = state.get(prefix + "q") || "";
    bar.appendChild(el("label", {}, "search "));
    bar.lastChild.appendChild(search);
    var controls = [];
    columns.forEach(function (column, i) {
      if (column.filter === "select") {
        var values = Array.from(new Set(rows.map(function (r) { return r[i]; }))).sort(compare);
        var select = el("select", {"data-filter": column.key});
        select.appendChild(el("option", {value: ""}, "all"));
        values.forEach(function (v) { select.appendChild(el("option", {value: String(v)}, show(v, column))); });
        select.value = state.get(prefix + column.key) || "";
        var label = el("label", {}, column.label + " ");
        label.appendChild(select);
        bar.appendChild(label);
        controls.push({kind: "select", index: i, node: select, key: column.key});
      } else if (column.filter === "range") {
        ["min", "max"].forEach(function (end) {
          var input = el("input", {type: "number", step: "any", placeholder: end, "data-filter": end + "." + column.key, size: "6"});
          input.value = state.get(prefix + end + "." + column.key) || "";
          controls.push({kind: end, index: i, node: input, key: end + "." + column.key});
        });
        var range = el("label", {"class": "range"}, column.label + " ");
        range.appendChild(controls[controls.length - 2].node);
        range.appendChild(document.createTextNode(" to "));
        range.appendChild(controls[controls.length - 1].node);
        bar.appendChild(range);
      }
    });
    var count = el("span", {"class": "count"});
    bar.appendChild(count);
    var table = el("table", {"class": "explorer"});
    var head = el("tr");
    columns.forEach(function (column) {
      var th = el("th", {"data-key": column.key, title: "sort by " + column.label}, column.label);
      th.addEventListener("click", function () {
        var now = state.get(prefix + "sort");
        setState(prefix + "sort", now === column.key ? "-" + column.key : column.key);
        render();
      });
      head.appendChild(th);
    });
    var thead = el("thead");
    thead.appendChild(head);
    table.appendChild(thead);
    var body = el("tbody");
    table.appendChild(body);
    root.appendChild(bar);
    root.appendChild(table);

    function visible() {
      var text = (state.get(prefix + "q") || "").toLowerCase();
      var chosen = [];
      for (var r = 0; r < rows.length; r++) {
        var row = rows[r], keep = true;
        for (var c = 0; c < controls.length && keep; c++) {
          var control = controls[c], wanted = state.get(prefix + control.key), value = row[control.index];
          if (!wanted) continue;
          if (control.kind === "select") keep = String(value) === wanted;
          else if (control.kind === "min") keep = value !== null && value >= parseFloat(wanted);
          else keep = value !== null && value <= parseFloat(wanted);
        }
        if (keep && text) {
          keep = row.some(function (v) { return v !== null && String(v).toLowerCase().indexOf(text) >= 0; });
        }
        if (keep) chosen.push(r);
      }
      var sort = state.get(prefix + "sort") || data.sort || "";
      var descending = sort.charAt(0) === "-", key = descending ? sort.slice(1) : sort;
      var index = columns.findIndex(function (c) { return c.key === key; });
      if (index >= 0) {
        chosen.sort(function (a, b) {
          var order = compare(rows[a][index], rows[b][index]);
          if (descending && rows[a][index] !== null && rows[b][index] !== null) order = -order;
          return order || a - b;
        });
      }
      return {rows: chosen, key: index >= 0 ? key : "", descending: descending};
    }

    function render() {
      var view = visible(), html = [];
      view.rows.forEach(function (r) {
        html.push('<tr data-row="' + r + '">');
        columns.forEach(function (column, i) {
          var text = esc(show(rows[r][i], column)), href = links[column.key] && links[column.key][r];
          html.push("<td" + (column.type === "number" ? ' class="num"' : "") + ">" +
                    (href ? '<a href="' + esc(href) + '">' + text + "</a>" : text) + "</td>");
        });
        html.push("</tr>");
      });
      body.innerHTML = html.join("");
      Array.from(head.children).forEach(function (th) {
        var on = th.getAttribute("data-key") === view.key;
        th.setAttribute("aria-sort", on ? (view.descending ? "descending" : "ascending") : "none");
      });
      count.textContent = view.rows.length + " of " + rows.length + " rows";
      root.setAttribute("data-shown", String(view.rows.length));
    }

    search.addEventListener("input", function () { setState(prefix + "q", search.value.trim()); render(); });
    controls.forEach(function (control) {
      control.node.addEventListener(control.kind === "select" ? "change" : "input", function () {
        setState(prefix + control.key, control.node.value);
        render();
      });
    });
    render();
  }

  /* ---- where policy A lost to policy B ---- */
  function explorerLost(root) {
    var data = spec(root), bar = el("div", {"class": "filters"});
    var picks = {};
    ["a", "b"].forEach(function (side) {
      var select = el("select", {"data-filter": side});
      data.policies.forEach(function (p) { select.appendChild(el("option", {value: p}, p)); });
      var wanted = state.get("lost." + side);
      select.value = data.policies.indexOf(wanted) >= 0 ? wanted : data[side];
      var label = el("label", {}, side === "a" ? "episodes where " : " lost to ");
      label.appendChild(select);
      bar.appendChild(label);
      picks[side] = select;
    });
    var count = el("span", {"class": "count"});
    bar.appendChild(count);
    var table = el("table", {"class": "explorer"});
    root.appendChild(bar);
    root.appendChild(table);

    function render() {
      var a = picks.a.value, b = picks.b.value, fa = data.finals[a], fb = data.finals[b], lost = [];
      data.episodes.forEach(function (episode, i) { if (fa[i] < fb[i]) lost.push(i); });
      lost.sort(function (i, j) { return (fa[i] - fb[i]) - (fa[j] - fb[j]) || i - j; });
      var html = ["<thead><tr><th>episode</th><th>" + esc(a) + " final (%)</th><th>" + esc(b) +
                  " final (%)</th><th>" + esc(a) + " − " + esc(b) + "</th></tr></thead><tbody>"];
      lost.forEach(function (i) {
        var name = "episode " + data.episodes[i], href = data.links[i];
        html.push('<tr data-row="' + i + '"><td>' + (href ? '<a href="' + esc(href) + '">' + name + "</a>" : name) +
                  '</td><td class="num">' + (100 * fa[i]).toFixed(1) + '</td><td class="num">' + (100 * fb[i]).toFixed(1) +
                  '</td><td class="num">' + (100 * (fa[i] - fb[i])).toFixed(1) + "</td></tr>");
      });
      table.innerHTML = html.join("") + "</tbody>";
      count.textContent = a + " ended below " + b + " in " + lost.length + " of " + data.episodes.length + " episodes";
      root.setAttribute("data-shown", String(lost.length));
    }

    ["a", "b"].forEach(function (side) {
      picks[side].addEventListener("change", function () { setState("lost." + side, picks[side].value); render(); });
    });
    render();
  }

  /* ---- a step scrubber: every policy in lockstep ---- */
  var COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
  var SVG = "http://www.w3.org/2000/svg";

  function svg(tag, attrs) {
    var node = document.createElementNS(SVG, tag);
    Object.keys(attrs || {}).forEach(function (k) { node.setAttribute(k, attrs[k]); });
    return node;
  }

  var VIRIDIS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];

  function viridis(t) {  // 0..1 to the viridis colour map, five stops apart
    t = Math.max(0, Math.min(1, t)) * (VIRIDIS.length - 1);
    var i = Math.min(Math.floor(t), VIRIDIS.length - 2), f = t - i, a = VIRIDIS[i], b = VIRIDIS[i + 1];
    return "rgb(" + [0, 1, 2].map(function (k) { return Math.round(a[k] + f * (b[k] - a[k])); }).join(",") + ")";
  }

  function explorerScrubber(root) {
    var data = spec(root), last = data.steps - 1;
    var bar = el("div", {"class": "scrubber"});
    var slider = el("input", {type: "range", min: "0", max: String(last), value: "0", step: "1", "aria-label": "step"});
    var label = el("span", {"class": "step"});
    bar.appendChild(el("label", {}, "step "));
    bar.lastChild.appendChild(slider);
    bar.appendChild(label);
    bar.appendChild(el("span", {"class": "hint"}, " (← / → keys)"));
    root.appendChild(bar);

    var plots = el("div", {"class": "plots"});
    // the score curve: every policy's true-identity score per step, the current step marked
    var W = 360, H = 200, L = 40, B = 28;
    var curve = svg("svg", {width: W, height: H, "class": "curve", viewBox: "0 0 " + W + " " + H});
    var sx = function (s) { return L + (W - L - 10) * s / Math.max(last, 1); };
    var lowest = Math.min.apply(null, data.policies.map(function (p) { return Math.min.apply(null, p.score); }));
    var floor = Math.max(0, Math.floor(10 * lowest - 0.5) / 10);  // the axis starts a little under the lowest score
    var sy = function (v) { return H - B - (H - B - 10) * (v - floor) / (1 - floor || 1); };
    curve.appendChild(svg("line", {x1: L, y1: sy(floor), x2: L, y2: sy(1), stroke: "#999"}));
    curve.appendChild(svg("line", {x1: L, y1: sy(floor), x2: W - 10, y2: sy(floor), stroke: "#999"}));
    [floor, (floor + 1) / 2, 1].forEach(function (v) {
      var t = svg("text", {x: L - 4, y: sy(v) + 4, "text-anchor": "end", "font-size": 10});
      t.textContent = String(Math.round(100 * v));
      curve.appendChild(t);
    });
    var xl = svg("text", {x: (W + L) / 2, y: H - 6, "text-anchor": "middle", "font-size": 11});
    xl.textContent = "step; true-identity score (%)";
    curve.appendChild(xl);
    var cursor = svg("line", {y1: sy(floor), y2: sy(1), stroke: "#555", "stroke-dasharray": "3 3", "class": "cursor"});
    curve.appendChild(cursor);
    // the camera on the score landscape (replay: the recorded grid; live: the visited cells, coloured by score)
    var S = 260, M = 30;
    var land = svg("svg", {width: S + M, height: S + M, "class": "landscape", viewBox: "0 0 " + (S + M) + " " + (S + M)});
    var scape = data.landscape, all = [];
    data.policies.forEach(function (p) { p.pos.forEach(function (q) { all.push(q); }); });
    var x0, x1, y0, y1;
    if (scape) { x0 = -0.5; x1 = scape.cols - 0.5; y0 = -0.5; y1 = scape.rows - 0.5; }
    else {
      x0 = Math.min.apply(null, all.map(function (q) { return q[0]; })) - 1;
      x1 = Math.max.apply(null, all.map(function (q) { return q[0]; })) + 1;
      y0 = Math.min.apply(null, all.map(function (q) { return q[1]; })) - 1;
      y1 = Math.max.apply(null, all.map(function (q) { return q[1]; })) + 1;
      var span = Math.max(x1 - x0, y1 - y0);
      x1 = x0 + span; y1 = y0 + span;
    }
    var px = function (x) { return M + S * (x - x0) / (x1 - x0); };
    var py = function (y) { return S * (1 - (y - y0) / (y1 - y0)); };  // + = up
    if (scape && scape.image) {
      land.appendChild(svg("image", {href: scape.image, x: M, y: 0, width: S, height: S, preserveAspectRatio: "none"}));
    } else {
      var cell = S / (x1 - x0), seen = [];
      data.policies.forEach(function (p) { p.score.forEach(function (v, s) { if (p.detected[s]) seen.push(v); }); });
      var low = Math.min.apply(null, seen.concat([1])), high = Math.max.apply(null, seen.concat([0]));
      data.policies.forEach(function (p) {
        p.pos.forEach(function (q, s) {
          var t = high > low ? (p.score[s] - low) / (high - low) : 1;
          land.appendChild(svg("rect", {x: px(q[0] - 0.5), y: py(q[1] + 0.5), width: cell, height: cell,
                                        fill: p.detected[s] ? viridis(t) : "#ccc"}));
        });
      });
      if (seen.length) {
        var key = svg("text", {x: M + 4, y: 12, "font-size": 10});
        key.textContent = "cells visited: score " + (100 * low).toFixed(0) + " % (dark) to " + (100 * high).toFixed(0) + " % (yellow)";
        land.appendChild(key);
      }
    }
    var axes = data.axes || ["column (+ = right)", "row (+ = up)"];
    var ax = svg("text", {x: M + S / 2, y: S + 20, "text-anchor": "middle", "font-size": 11});
    ax.textContent = axes[0];
    land.appendChild(ax);
    var ay = svg("text", {x: 12, y: S / 2, "text-anchor": "middle", "font-size": 11, transform: "rotate(-90 12 " + S / 2 + ")"});
    ay.textContent = axes[1];
    land.appendChild(ay);

    var panels = el("div", {"class": "panels"});
    var views = data.policies.map(function (p, i) {
      var colour = COLOURS[i % COLOURS.length];
      curve.appendChild(svg("polyline", {fill: "none", stroke: colour, "stroke-width": 2,
        points: p.score.map(function (v, s) { return sx(s) + "," + sy(v); }).join(" ")}));
      var path = svg("polyline", {fill: "none", stroke: colour, "stroke-width": 2, "stroke-opacity": 0.8});
      land.appendChild(path);
      var dot = svg("circle", {r: 5, fill: colour, stroke: "#000", "class": "marker", "data-policy": p.name});
      curve.appendChild(dot);
      var spot = svg("circle", {r: 6, fill: colour, stroke: "#fff", "stroke-width": 2, "class": "position", "data-policy": p.name});
      land.appendChild(spot);
      var panel = el("div", {"class": "panel", "data-policy": p.name});
      var title = el("h3", {}, p.name);
      title.style.color = colour;
      panel.appendChild(title);
      var frame = el("img", {"class": "frame", alt: p.name + ": the view"});
      var face = el("img", {"class": "face", alt: p.name + ": face crop"});
      var depth = el("img", {"class": "depth", alt: p.name + ": depth crop"});
      var lost = el("div", {"class": "lost"}, "no face");
      var crops = el("div", {"class": "crops"});
      crops.appendChild(face);
      crops.appendChild(depth);
      crops.appendChild(lost);
      panel.appendChild(frame);
      panel.appendChild(crops);
      var text = el("p", {"class": "score"});
      panel.appendChild(text);
      panels.appendChild(panel);
      return {p: p, frame: frame, face: face, depth: depth, lost: lost, text: text, dot: dot, spot: spot, path: path};
    });
    plots.appendChild(curve);
    plots.appendChild(land);
    root.appendChild(plots);
    root.appendChild(panels);

    function go(step) {
      step = Math.max(0, Math.min(last, step));
      slider.value = String(step);
      label.textContent = " " + step + " of " + last;
      cursor.setAttribute("x1", sx(step));
      cursor.setAttribute("x2", sx(step));
      views.forEach(function (v) {
        var p = v.p, s = Math.min(step, p.score.length - 1);
        if (p.frames[s]) v.frame.setAttribute("src", p.frames[s]);
        var seen = Boolean(p.faces[s]);
        v.face.style.display = v.depth.style.display = seen ? "" : "none";
        v.lost.style.display = seen ? "none" : "";
        if (seen) { v.face.setAttribute("src", p.faces[s]); }
        if (seen && p.depths[s]) v.depth.setAttribute("src", p.depths[s]);
        v.text.textContent = "step " + s + ": score " + (100 * p.score[s]).toFixed(1) + " %, " +
          (p.detected[s] ? "face detected" : "face lost") + (p.moves[s] ? "; next move: " + p.moves[s] : "");
        v.dot.setAttribute("cx", sx(s));
        v.dot.setAttribute("cy", sy(p.score[s]));
        v.spot.setAttribute("cx", px(p.pos[s][0]));
        v.spot.setAttribute("cy", py(p.pos[s][1]));
        v.path.setAttribute("points", p.pos.slice(0, s + 1).map(function (q) { return px(q[0]) + "," + py(q[1]); }).join(" "));
      });
      root.setAttribute("data-step", String(step));
    }

    slider.addEventListener("input", function () { go(parseInt(slider.value, 10)); });
    document.addEventListener("keydown", function (event) {
      if (event.target && /INPUT|SELECT|TEXTAREA/.test(event.target.tagName) && event.target !== slider) return;
      if (event.key === "ArrowRight" || event.key === "ArrowLeft") {
        event.preventDefault();
        go(parseInt(slider.value, 10) + (event.key === "ArrowRight" ? 1 : -1));
      }
    });
    go(0);
  }

  var kinds = {table: explorerTable, lost: explorerLost, scrubber: explorerScrubber};
  document.querySelectorAll("[data-explorer]").forEach(function (root) { kinds[root.getAttribute("data-explorer")](root); });
  document.documentElement.setAttribute("data-explorer-ms", performance.now().toFixed(1));  // from navigation start: benchmarks/viewer.py
  document.documentElement.setAttribute("data-explorer-ready", "1");
})();
