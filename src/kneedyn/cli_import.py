"""``kneedyn section-mesh`` and ``kneedyn import-opensim``: meshes and OpenSim knees into kneedyn.

Registered on the main app by :func:`register`; numpy and the geometry load inside the commands,
so ``kneedyn --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.markup import escape
from rich.table import Table


def register(app: typer.Typer) -> None:
    """Add the two commands to ``app``."""
    from .cli import input_errors, out

    @app.command("section-mesh")
    @input_errors
    def section_mesh_cmd(
        mesh: Annotated[Path, typer.Argument(help="A triangle mesh: binary or ASCII STL.")],
        plane: Annotated[str, typer.Option(help="The cutting plane, axis=offset in the mesh's frame [m], e.g. \"z=0.02\".")] = "z=0",
        side: Annotated[str, typer.Option(help="The articular edge: superior, inferior, anterior or posterior.")] = "superior",
        points: Annotated[int, typer.Option(help="Number of evenly spaced points along the edge.")] = 60,
        trim: Annotated[float, typer.Option(help="Leave this much [m] off each end of the section.")] = 0.0,
        max_slope: Annotated[Optional[float], typer.Option(help="Keep the run of the edge around its extreme whose slope stays "
                                                          "within this [deg] (drops a cartilage plate's rim).")] = None,
        unit: Annotated[str, typer.Option(help="The mesh's length unit: m, cm or mm (the points are written in m).")] = "m",
        out_file: Annotated[Path, typer.Option("--out", help="CSV of the edge's points (x_m, y_m), for kneedyn fit-profile.")] = Path("points.csv"),
    ) -> None:
        """The articular edge of a mesh's plane section, as points for kneedyn fit-profile."""
        from .errors import InputError
        from .mesh import section_mesh

        if out_file.suffix.lower() != ".csv":
            raise InputError("--out", f"the points are written as .csv, got {out_file.name!r}.")
        sec = section_mesh(mesh, plane, side, points=points, trim=trim, unit=unit, max_slope_deg=max_slope)
        sec.write_csv(out_file)
        out.print(f"{sec.u.size} points of the {sec.side} edge of {escape(str(mesh))} cut by {sec.plane} "
                  f"({sec.n_segments} segments): {sec.columns[0]} {sec.u.min() * 1e3:.2f} to {sec.u.max() * 1e3:.2f} mm, "
                  f"{sec.columns[1]} {sec.v.min() * 1e3:.2f} to {sec.v.max() * 1e3:.2f} mm -> {escape(str(out_file))}")

    @app.command("import-opensim")
    @input_errors
    def import_opensim_cmd(
        osim: Annotated[Path, typer.Argument(help="An OpenSim model (.osim), read as XML.")],
        plane: Annotated[str, typer.Option(help="The plane of the kneedyn model (sagittal).")] = "sagittal",
        compartment_z: Annotated[float, typer.Option(help="z [m] of the tibiofemoral section in the femur frame "
                                                     "(lenhart2015: -0.020, the medial compartment).")] = -0.020,
        patella_z: Annotated[float, typer.Option(help="z [m] of the patellar section in the patella frame.")] = 0.0,
        geometry: Annotated[Optional[Path], typer.Option(help="The mesh directory (default: Geometry beside the .osim).")] = None,
        femoral_cartilage: Annotated[Optional[float], typer.Option(help="Cartilage thickness [m] laid on the femoral subchondral "
                                                                   "bone when the femoral cartilage mesh is missing "
                                                                   "(default: the file's nominal thickness).")] = None,
        tibiofemoral_contact: Annotated[str, typer.Option(help="elastic-foundation-log (the file's), elastic-foundation or "
                                                          "rigid (the paper's; kneedyn verify needs it).")] = "elastic-foundation-log",
        name: Annotated[Optional[str], typer.Option(help="The model's name (default: the file's stem + -sagittal).")] = None,
        points_dir: Annotated[Optional[Path], typer.Option(help="Also write the fitted section points here (one CSV per profile).")] = None,
        path_lengths: Annotated[Optional[Path], typer.Option(help="CSV name,length_m: each bundle's 3-D length at the default pose "
                                                            "(OpenSim's, with wrapping) for its reference strain; default: "
                                                            "the straight path through its path points.")] = None,
        opensim_paths: Annotated[bool, typer.Option(help="Compute those lengths with OpenSim (the opensim extra).")] = False,
        save_path_lengths: Annotated[Optional[Path], typer.Option(help="Write the path lengths used to this CSV.")] = None,
        out_file: Annotated[Path, typer.Option("--out", help="The kneedyn model file (.toml).")] = Path("knee.toml"),
    ) -> None:
        """An OpenSim knee as a sagittal kneedyn model file: bodies, ligament bundles, quadriceps,
        profiles fitted to mesh sections, elastic-foundation contact."""
        import numpy as np

        from .atomic import write_text
        from .errors import InputError
        from .osim_import import import_opensim, opensim_path_lengths, read_path_lengths, write_path_lengths
        from .presets import load_model

        if out_file.suffix.lower() != ".toml":
            raise InputError("--out", f"the model file is written as .toml, got {out_file.name!r}.")
        if opensim_paths and path_lengths is not None:
            raise InputError("--path-lengths", "give --path-lengths or --opensim-paths, not both.")
        lengths = opensim_path_lengths(osim) if opensim_paths else (read_path_lengths(path_lengths) if path_lengths else None)
        res = import_opensim(osim, plane=plane, compartment_z=compartment_z, patella_z=patella_z, geometry=geometry,
                             femoral_cartilage=femoral_cartilage, tibiofemoral_contact=tibiofemoral_contact, name=name,
                             points_dir=points_dir, path_lengths=lengths)
        if save_path_lengths is not None:
            write_path_lengths(save_path_lengths, lengths or {p.name: p.length_3d for p in res.projected})
        write_text(out_file, res.toml)
        load_model(out_file)  # the file it wrote must load
        r = res.report
        out.print(f"{escape(str(osim))}: {r['n_bodies']} bodies, {r['n_bundles']} Blankevoort1991Ligament bundles "
                  f"({r['n_tibiofemoral']} femur-tibia, {r['n_patellar_tendon']} patellar tendon, {len(r['dropped'])} not carried), "
                  f"{r['n_muscles']} muscles ({len(r['quadriceps'])} quadriceps, {r['quadriceps_max_isometric_force']:.0f} N)")
        how = "OpenSim's paths, wrapping included" if r["path_lengths"] == "opensim" else "straight paths"
        tab = Table(title=f"ligament groups at the reference pose (3-D lengths: {how}; means)")
        for col in ("group", "bundles", "3-D length [mm]", "straight [mm]", "projected [mm]", "reference strain"):
            tab.add_column(escape(col), justify="right")
        for g, d in r["groups"].items():
            tab.add_row(g, str(d["n"]), f"{np.mean(d['length_3d_mm']):.1f}", f"{np.mean(d['length_straight_mm']):.1f}",
                        f"{np.mean(d['length_2d_mm']):.1f}", f"{min(d['strain_ref']):+.3f} to {max(d['strain_ref']):+.3f}")
        out.print(tab)
        tab = Table(title="profiles fitted to the mesh sections (F test, 95 %)")
        for col in ("profile", "points", "degree", "residual sd [mm]", "domain [mm]"):
            tab.add_column(escape(col), justify="right")
        for p, d in r["profiles"].items():
            tab.add_row(p, str(d["n_points"]), str(d["degree"]), f"{d['residual_sd_mm']:.3f}",
                        f"{d['domain_mm'][0]:.1f} to {d['domain_mm'][1]:.1f}")
        out.print(tab)
        if r["femur_reconstructed"]:
            out.print(f"the femoral cartilage mesh is missing: the femoral surfaces are the subchondral bone with "
                      f"{r['femoral_cartilage_m'] * 1e3:g} mm of cartilage laid on it")
        out.print(f"-> {escape(str(out_file))}")
