"""``report.html``: one self-contained page per evaluation, to explore it in a browser.

    write_report(out / "report.html", {"MPC": episodes, "PPO": other_episodes}, title)

The page needs no network: plotly.js is inlined (``plotly.offline.get_plotlyjs``), the data is
one JSON block. It holds:

* the summary table (``report.AGGREGATES`` per agent);
* the per-mission table, one row per mission (scenario and seed), with each agent's outcome and
  metrics: sortable by clicking a column, filterable by outcome (every mission, where the agents
  differ, where one failed);
* for the mission clicked, a 3D view (plotly ``scatter3d`` and ``mesh3d``) of every agent's path
  with the obstacle and the numbered waypoints, which the reader can rotate and zoom.

Paths are stored at the control instants, thinned to at most ``MAX_POINTS`` points and rounded to
1 cm, so that the 300-mission comparison of six agents stays near 10 MB.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from wpmpc_gym.files import write_atomic

from .report import AGGREGATES, success

#: Points per path in the page (thinned evenly; the first and last are kept).
MAX_POINTS = 160
#: Per-mission columns: (title, metric key, digits).
MISSION_COLUMNS = [("cross-track RMS [m]", "cross_track_rms_m", 3), ("speed / v_ref", "speed_ratio", 3),
                   ("time to last wp [s]", "time_to_last_waypoint_s", 1), ("min clearance [m]", "min_clearance_m", 2)]


def outcome(m: dict) -> str:
    if m["collision"]:
        return "collided"
    if m.get("position_box_violations", 0) > 0:
        return "left the box"
    return "success" if success(m) else "incomplete"


def _number(x: Any, digits: int) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return round(v, digits) if math.isfinite(v) else None


def _thin(path: np.ndarray) -> list[list[float]]:
    p = np.asarray(path, dtype=float)
    if len(p) > MAX_POINTS:
        idx = np.unique(np.linspace(0, len(p) - 1, MAX_POINTS).round().astype(int))
        p = p[idx]
    return np.round(p, 2).tolist()


def _obstacle_mesh(obstacle: Any) -> dict | None:
    """Triangles (plotly mesh3d's x, y, z, i, j, k) of the obstacle's faces, fanned from each face's first vertex."""
    if obstacle is None:
        return None
    from wpmpc_gym.render3d import face_polygons

    faces, _ = face_polygons(obstacle.normals, obstacle.offsets, obstacle.vertices)
    pts: list[list[float]] = []
    tri: list[tuple[int, int, int]] = []
    for f in faces:
        base = len(pts)
        pts += np.round(f, 3).tolist()
        tri += [(base, base + a, base + a + 1) for a in range(1, len(f) - 1)]
    x, y, z = (list(c) for c in zip(*pts))
    i, j, k = (list(c) for c in zip(*tri))
    return {"x": x, "y": y, "z": z, "i": i, "j": j, "k": k}


def _key(ep: Any) -> str:
    return f"{ep.scenario.name} | seed {ep.scenario.seed}"


def report_data(agents: dict[str, list]) -> dict:
    """The page's JSON: agents, summary rows, and one record per mission."""
    from .report import bootstrap_ci

    names = list(agents)
    summary = []
    for title, fn, stat in AGGREGATES:
        rate = stat == "mean" and "per 1,000" not in title
        row = {"name": title if stat == "mean" else f"{title}, median", "values": [],
               "digits": 1 if stat == "mean" else 3, "unit": " %" if rate else ""}
        for a in names:
            vals = np.array([fn(e.metrics) for e in agents[a]], dtype=float)
            est, lo, hi = bootstrap_ci(vals, stat) if len(vals) else (math.nan,) * 3
            row["values"].append([_number(est, 3), _number(lo, 3), _number(hi, 3)])
        summary.append(row)
    missions: dict[str, dict] = {}
    for a, eps in agents.items():
        for e in eps:
            k = _key(e)
            rec = missions.get(k)
            if rec is None:
                w = np.asarray(e.mission.waypoints, dtype=float)
                rec = missions[k] = {"key": k, "labels": dict(e.scenario.labels), "seed": e.scenario.seed,
                                     "waypoints": np.round(w, 3).tolist(),
                                     "obstacle": _obstacle_mesh(e.mission.obstacle),
                                     "speed": _number(e.mission.reference_speed, 2), "agents": {}}
            rec["agents"][a] = {"outcome": outcome(e.metrics), "path": _thin(e.path),
                                **{key: _number(e.metrics.get(key), d) for _, key, d in MISSION_COLUMNS}}
    return {"agents": names, "summary": summary, "columns": [[t, k] for t, k, _ in MISSION_COLUMNS],
            "missions": list(missions.values())}


PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<style>
body{font:14px/1.4 system-ui,sans-serif;margin:16px;color:#222}
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 6px;text-align:right}
th{background:#eef;cursor:pointer;position:sticky;top:0}td.l,th.l{text-align:left}
tr.sel{background:#ffd}tr:hover{background:#f5f5ff}
.success{color:#1a7f37}.collided{color:#c62828;font-weight:bold}.incomplete{color:#b26a00}.left{color:#6a1b9a}
#wrap{display:flex;gap:16px;align-items:flex-start}#left{max-height:80vh;overflow:auto;flex:1}
#view{width:720px;height:600px;border:1px solid #ccc}
</style></head><body>
<h1>__TITLE__</h1>
<p>Self-contained report written by the evaluation (no network needed). Click a column to sort,
a mission to see every agent's path in 3D (drag to rotate, scroll to zoom).</p>
<h2>Summary</h2><div id="summary"></div>
<h2>Missions</h2>
<label>show <select id="filter"><option value="all">every mission</option>
<option value="differ">missions where the agents' outcomes differ</option>
<option value="failed">missions where an agent failed</option></select></label>
<span id="count"></span>
<div id="wrap"><div id="left"><table id="missions"></table></div><div id="view"></div></div>
<script>__PLOTLY__</script>
<script id="data" type="application/json">__DATA__</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("data").textContent);
const A = D.agents, COLORS = ["#1f5ac8","#e8590c","#2b8a3e","#862e9c","#c92a2a","#0b7285","#5c940d"];
function esc(s){return String(s).replace(/[&<>"]/g,c=>({"&":"&amp;","<":"&lt;",">":"&gt;",'"':"&quot;"}[c]));}
function fmt(v,d){return v===null||v===undefined?"-":Number(v).toFixed(d);}
(function summary(){
  let h = "<table><tr><th class=l>metric</th>"+A.map(a=>"<th>"+esc(a)+"</th>").join("")+"</tr>";
  for (const r of D.summary){
    h += "<tr><td class=l>"+esc(r.name)+"</td>"+r.values.map(v=>"<td>"+fmt(v[0],r.digits)+r.unit+" ["+fmt(v[1],r.digits)+", "+fmt(v[2],r.digits)+"]</td>").join("")+"</tr>";
  }
  document.getElementById("summary").innerHTML = h+"</table>";
})();
let sortKey = null, sortDir = 1, selected = null;
function value(m, key){
  if (key === "mission") return m.key;
  const [a, col] = key.split("\\u0001");
  const r = m.agents[a]; if (!r) return null;
  return col === "outcome" ? r.outcome : r[col];
}
function rows(){
  const f = document.getElementById("filter").value;
  let ms = D.missions.filter(m=>{
    const o = A.map(a=>m.agents[a]?m.agents[a].outcome:"-");
    if (f === "differ") return new Set(o).size > 1;
    if (f === "failed") return o.some(x=>x!=="success");
    return true;
  });
  if (sortKey !== null){
    ms = ms.slice().sort((x,y)=>{const a=value(x,sortKey), b=value(y,sortKey);
      if (a===b) return 0; if (a===null) return 1; if (b===null) return -1; return (a<b?-1:1)*sortDir;});
  }
  return ms;
}
function table(){
  const cols = [["mission","mission"]];
  for (const a of A){ cols.push([a+": outcome", a+"\\u0001outcome"]);
    for (const [t,k] of D.columns) cols.push([a+": "+t, a+"\\u0001"+k]); }
  const ms = rows();
  let h = "<tr>"+cols.map(c=>"<th data-k='"+esc(c[1])+"' class="+(c[1]==="mission"?"l":"")+">"+esc(c[0])+(sortKey===c[1]?(sortDir>0?" \\u25b2":" \\u25bc"):"")+"</th>").join("")+"</tr>";
  for (const m of ms){
    h += "<tr data-key='"+esc(m.key)+"'"+(m.key===selected?" class=sel":"")+"><td class=l>"+esc(m.key)+"</td>";
    for (const a of A){ const r = m.agents[a];
      if (!r){ h += "<td>-</td>"+D.columns.map(()=>"<td>-</td>").join(""); continue; }
      h += "<td class='"+r.outcome.split(" ")[0]+"'>"+esc(r.outcome)+"</td>"+D.columns.map(c=>"<td>"+fmt(r[c[1]],3)+"</td>").join("");
    }
    h += "</tr>";
  }
  const t = document.getElementById("missions"); t.innerHTML = h;
  document.getElementById("count").textContent = ms.length+" of "+D.missions.length+" missions";
  for (const th of t.querySelectorAll("th")) th.onclick = ()=>{const k=th.dataset.k; sortDir = sortKey===k?-sortDir:1; sortKey=k; table();};
  for (const tr of t.querySelectorAll("tr[data-key]")) tr.onclick = ()=>{selected=tr.dataset.key; table(); view(selected);};
}
function view(key){
  const m = D.missions.find(x=>x.key===key); if (!m) return;
  const traces = [];
  const w = m.waypoints;
  traces.push({type:"scatter3d",mode:"lines+markers+text",name:"waypoints",x:w.map(p=>p[0]),y:w.map(p=>p[1]),z:w.map(p=>p[2]),
    text:w.map((_,i)=>String(i+1)),textposition:"top center",line:{color:"#888",dash:"dash",width:2},marker:{size:4,color:"#333"}});
  if (m.obstacle) traces.push(Object.assign({type:"mesh3d",name:"obstacle",color:"#d9480f",opacity:0.55,flatshading:true}, m.obstacle));
  A.forEach((a,n)=>{const r=m.agents[a]; if(!r) return; const p=r.path;
    traces.push({type:"scatter3d",mode:"lines",name:a+" ("+r.outcome+")",x:p.map(q=>q[0]),y:p.map(q=>q[1]),z:p.map(q=>q[2]),line:{color:COLORS[n%COLORS.length],width:5}});});
  Plotly.react("view", traces, {title:{text:esc(m.key)+" (v_ref "+m.speed+" m/s)",font:{size:12}},margin:{l:0,r:0,t:30,b:0},
    scene:{aspectmode:"data",xaxis:{title:"X_G [m]"},yaxis:{title:"Y_G [m]"},zaxis:{title:"Z_G [m]"}},legend:{x:0,y:1}});
  window.viewDrawn = key;
}
document.getElementById("filter").onchange = table;
table();
if (D.missions.length){ selected = D.missions[0].key; table(); view(selected); }
</script></body></html>
"""


def write_report(path: str | Path, agents: dict[str, list], title: str) -> Path:
    """Write the page for ``agents`` ({label: episodes}) to ``path`` (atomically)."""
    from plotly.offline import get_plotlyjs

    data = json.dumps(report_data(agents), separators=(",", ":"), allow_nan=False)
    data = data.replace("</", "<\\/")  # no "</script>" inside the JSON block
    page = (PAGE.replace("__TITLE__", html.escape(title)).replace("__DATA__", data)
            .replace("__PLOTLY__", get_plotlyjs()))
    return write_atomic(path, page)
