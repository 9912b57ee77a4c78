"""Render an exported OpenSim knee from its own geometry: docs/figures/opensim-export.png.

    .venv/bin/kneedyn run --preset moeinzadeh1983-blankevoort --pulse expsine --t-end 0.3 --out run.parquet
    .venv/bin/kneedyn export-opensim --motion run.parquet --out knee.osim
    .venv/bin/python examples/opensim_render.py knee.osim knee.mot docs/figures/opensim-export.png

Everything drawn comes from OpenSim: the model file, its profile meshes (transformed by the
tibia's pose that OpenSim computes from the motion's coordinates) and the ligaments' path
points in ground.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import opensim as osim  # noqa: E402


def mesh_curve(path: Path) -> np.ndarray:
    """The ribbon's z < 0 edge: the profile curve in its body frame."""
    v = [tuple(map(float, line.split()[1:4])) for line in path.read_text().splitlines() if line.startswith("v ")]
    v = np.array(v)
    return v[v[:, 2] < 0, :2]


def main(model_file: str, motion_file: str, out: str) -> None:
    osim.Logger.setLevelString("warn")
    model = osim.Model(model_file)
    state = model.initSystem()
    motion = osim.TimeSeriesTable(motion_file)
    times = np.array(motion.getIndependentColumn())
    deg = motion.getTableMetaDataString("inDegrees") == "yes"
    names = list(motion.getColumnLabels())
    here = Path(model_file).parent
    meshes = {}
    for b in [model.getGround(), *[model.getBodySet().get(i) for i in range(model.getBodySet().getSize())]]:
        geo = b.getPropertyByName("attached_geometry")
        for i in range(geo.size()):
            mesh = osim.Mesh.safeDownCast(b.get_attached_geometry(i))
            meshes[mesh.getName()] = (b, mesh_curve(here / mesh.getGeometryFilename()))
    fig, ax = plt.subplots(figsize=(5.5, 6.5))
    picks = np.linspace(0, len(times) - 1, 4).astype(int)
    colours = plt.cm.viridis(np.linspace(0.1, 0.9, len(picks)))
    for k, colour in zip(picks, colours):
        row = motion.getRowAtIndex(int(k))
        for j, name in enumerate(names):
            c = model.getCoordinateSet().get(name)
            value = row[j]
            if deg and c.getMotionType() == 1:  # rotational
                value = math.radians(value)
            c.setValue(state, value, False)
        model.realizePosition(state)
        for mname, (body, curve) in meshes.items():
            if body.getName() == "ground" and k != picks[0]:
                continue
            X = body.getTransformInGround(state)
            R = X.R().asMat33()
            p = X.p()
            rot = np.array([[R.get(0, 0), R.get(0, 1)], [R.get(1, 0), R.get(1, 1)]])
            xy = curve @ rot.T + np.array([p.get(0), p.get(1)])
            ax.plot(xy[:, 0] * 100, xy[:, 1] * 100, color="0.2" if body.getName() == "ground" else colour, lw=2)
        for i in range(model.getForceSet().getSize()):
            f = osim.Blankevoort1991Ligament.safeDownCast(model.getForceSet().get(i))
            if f is None:
                continue
            pts = f.getGeometryPath().getPathPointSet()
            xy = np.array([[pts.get(j).getLocationInGround(state).get(n) for n in range(2)] for j in range(pts.getSize())])
            ax.plot(xy[:, 0] * 100, xy[:, 1] * 100, color=colour, lw=1, ls="--")
        ax.annotate(f"t = {times[k]:.2f} s", xy=(0.02, 0.96 - 0.04 * list(picks).index(k)), xycoords="axes fraction",
                    color=colour)
    ax.set_aspect("equal")
    ax.set_xlabel("x, femur frame [cm] (anterior)")
    ax.set_ylabel("y [cm]")
    ax.set_title(f"{model.getName()} as exported to OpenSim:\nprofile meshes and ligament paths, posed by OpenSim")
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:4])
