"""`roadreg` command group: exit 0 done, 1 could not register, 2 bad input or usage."""
from __future__ import annotations

import json
import logging
import math
import sys

import click

from roadreg import __version__
from roadreg.errors import RoadregError
from roadreg.render.renderer import RenderOptions
from roadreg.render.values import APPEARANCES

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class RoadregGroup(click.Group):
    """Turns RoadregError and usage errors into one line on stderr and exit status 2 (no traceback)."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except RoadregError as exc:
            click.echo(f"roadreg: error: {exc}", err=True)
            ctx.exit(EXIT_BAD_INPUT)
        except click.UsageError as exc:
            command = exc.ctx.command_path if exc.ctx is not None else ctx.command_path
            click.echo(f"roadreg: error: {exc.format_message()} (see {command} --help)", err=True)
            ctx.exit(EXIT_BAD_INPUT)


device_option = click.option(
    "--device", default=None, metavar="auto|cpu|cuda",
    help="Compute device (default $ROADREG_DEVICE or auto: the GPU when there is one).",
)


@click.group(cls=RoadregGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="roadreg", message="%(prog)s %(version)s")
@click.option("-v", "--verbose", count=True, help="Log stages and timings (-vv for debug).")
@click.option("-q", "--quiet", is_flag=True, help="Only errors.")
def cli(verbose: int, quiet: bool) -> None:
    """Register roadside camera images to prior point clouds."""
    level = logging.ERROR if quiet else (logging.WARNING, logging.INFO, logging.DEBUG)[min(verbose, 2)]
    handler = logging.StreamHandler(sys.stderr)
    handler.addFilter(_not_a_laspy_error)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", handlers=[handler])


def _not_a_laspy_error(record: logging.LogRecord) -> bool:
    """laspy logs each read error before raising it, and the error then comes as roadreg's one line, naming the file."""
    return not (record.name.split(".")[0] == "laspy" and record.levelno >= logging.ERROR)


@cli.command()
@click.argument("cloud", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the statistics as JSON.")
def info(cloud: str, as_json: bool) -> None:
    """Points, bounds, fields, origin and density of a point cloud file."""
    from roadreg.io import read_cloud

    stats = read_cloud(cloud).statistics()
    if as_json:
        click.echo(json.dumps(stats, indent=2))
        return
    fmt = lambda v: ", ".join(f"{x:.3f}" for x in v)  # noqa: E731
    click.echo(f"file:       {cloud}")
    click.echo(f"points:     {stats['points']}" + (f" ({stats['dropped_nonfinite']} non-finite dropped)" if stats["dropped_nonfinite"] else ""))
    click.echo(f"fields:     {' '.join(stats['fields'])}")
    click.echo(f"origin:     {fmt(stats['origin'])}")
    click.echo(f"min:        {fmt(stats['min'])}")
    click.echo(f"max:        {fmt(stats['max'])}")
    click.echo(f"extent m:   {fmt(stats['extent'])}")
    click.echo(f"density:    {stats['density_per_m2']:.1f} points/m^2 over {stats['occupied_area_m2']:.0f} m^2 occupied")


@cli.command()
@click.option("--cloud", required=True, type=click.Path(dir_okay=False), help="Point cloud file.")
@click.option("--camera", required=True, type=click.Path(dir_okay=False), help="Intrinsics (camera.json, YAML).")
@click.option("--pose", required=True, type=click.Path(dir_okay=False), help="Pose file with T_cam_from_world.")
@click.option("--out", required=True, type=click.Path(dir_okay=False), help="View PNG to write.")
@click.option("--xyz-out", type=click.Path(dir_okay=False), help="NPZ of per-pixel xyz, depth, valid, gray.")
@click.option("--mode", type=click.Choice(["neighbor", "direct"]), default="neighbor", show_default=True)
@click.option("--radius", type=int, default=None, help="Neighbour radius in px (default: adaptive per pixel).")
@click.option("--xi", type=float, default=RenderOptions.xi, show_default=True, help="Foreground threshold (m).")
@click.option("--foreground", type=click.Choice(["plane", "depth"]), default=RenderOptions.foreground,
              show_default=True, help="Window points kept: near the surface's plane, or within xi in depth (the paper).")
@click.option("--appearance", type=click.Choice(APPEARANCES), default="auto", show_default=True)
@click.option("--scale", type=float, default=1.0, show_default=True, help="Render at this fraction of the resolution.")
@click.option("--crop-radius", type=float, default=None, help="Read only points within this many m of the camera.")
@device_option
def render(cloud, camera, pose, out, xyz_out, mode, radius, xi, foreground, appearance, scale, crop_radius,
           device) -> None:
    """Render a photorealistic view of CLOUD at POSE (and, with --xyz-out, the 3D point of every pixel)."""
    from roadreg.render.files import render_files

    opts = RenderOptions(mode=mode, radius=radius, xi=xi, foreground=foreground, appearance=appearance, scale=scale)
    result = render_files(cloud, camera, pose, out, xyz_out, opts, device, crop_radius)
    click.echo(f"wrote {out} ({result.camera.width}x{result.camera.height}, {result.valid.mean():.1%} of pixels rendered)")


@cli.command()
@click.option("--out", default="roadreg-demo", show_default=True, type=click.Path(file_okay=False), help="Output folder.")
@device_option
def demo(out: str, device: str | None) -> None:
    """Generate a synthetic scene, register it from its rough position and print the errors."""
    from roadreg.demo import run_demo

    s = run_demo(out, device)
    t = s["timings_s"]
    click.echo(f"{s['preset']} seed {s['seed']}: " + ("registered" if s["success"] else f"not registered: {s['reason']}")
               + f" in {t['total']:.1f} s (initial guess {t.get('initial_guess', 0):.1f} s, refinement {t.get('refine', 0):.1f} s)")
    if s["success"]:
        e = s["errors"]
        click.echo(f"pose error: {e['rotation_deg']:.3f} deg, camera centre {e['centre_m']:.3f} m ({s['stage']} pose)")
        if e.get("cones", {}).get("pairs"):
            c = e["cones"]
            click.echo(f"cone-pair ground distances ({c['pairs']} pairs): max {c['max_pct']:.2f} %, "
                       f"median {c['median_pct']:.2f} %, RMSE {c['rmse_pct']:.2f} %")
    click.echo(f"wrote {out}/registration (result.json, overlay.png, compare.png) and {out}/evaluation.json")
    sys.exit(EXIT_OK if s["success"] else EXIT_FAILED)


def register_options(*, crop_radius: float, matcher: str, up: str, view_step: float | None, no_refine: bool,
                     refine_method: str, edges: str, edge_model: str | None, seed: int, min_margin: float,
                     min_ground_gap: float):
    """RegisterOptions from the values of `registration_options` (the device aside)."""
    from roadreg.initial import InitialGuessOptions
    from roadreg.pipeline import RegisterOptions
    from roadreg.refine import RefineOptions

    return RegisterOptions(crop_radius_m=None if crop_radius == 0 else crop_radius,
                           initial=InitialGuessOptions(matcher=matcher, up=up, seed=seed,
                                                       view_step_fov=None if view_step == 0 else view_step),
                           refine=RefineOptions(method=refine_method, edges=edges, edge_model=edge_model, seed=seed),
                           do_refine=not no_refine, min_similarity_margin=min_margin, min_ground_gap=min_ground_gap)


def registration_options(f):
    """Options shared by register and batch."""
    from roadreg.edges import EDGE_METHODS
    from roadreg.initial import InitialGuessOptions
    from roadreg.match import MATCHERS
    from roadreg.pipeline import RegisterOptions
    from roadreg.refine import REFINE_METHODS, RefineOptions

    for opt in reversed([
        click.option("--crop-radius", type=float, default=300.0, show_default=True,
                     help="Read only the cloud within this many m of the position (0: all of it)."),
        click.option("--matcher", type=click.Choice(MATCHERS), default="auto", show_default=True,
                     help="Photo-to-render matcher of the initial guess."),
        click.option("--up", type=click.Choice(["z", "detect"]), default="z", show_default=True,
                     help="World up axis: +z, or detected from the ground around the position."),
        click.option("--view-step", type=float, default=InitialGuessOptions.view_step_fov, show_default=True,
                     metavar="F", help="Initial-guess views at most F of the camera's field of view apart, at least "
                     "8 yaws and pitches 10 and 22 deg (0: just those, however narrow the camera)."),
        click.option("--no-refine", is_flag=True, help="Stop after the initial guess."),
        click.option("--refine-method", type=click.Choice(REFINE_METHODS), default=RefineOptions.method,
                     show_default=True, help="Refinement of clouds with colour or intensity (geometry-only clouds: "
                     "pooled views, then the feature-metric alignment)."),
        click.option("--edges", type=click.Choice(EDGE_METHODS), default=RefineOptions.edges, show_default=True,
                     help="Edge extractor of the edges refinement (onnx: the network at --edge-model)."),
        click.option("--edge-model", type=click.Path(dir_okay=False),
                     help="ONNX edge network for --edges onnx: image (1,3,H,W) RGB 0-255 -> edge (1,1,H,W) in [0,1]."),
        click.option("--seed", default=0, show_default=True, type=int,
                     help="Seed of the random sample subsets and robust fits: same seed, same result."),
        click.option("--min-margin", type=float, default=RegisterOptions.min_similarity_margin, show_default=True,
                     help="Clouds with colour or intensity: refuse a pose whose view's local NCC with the photo is "
                     "not this much above the photo shifted 12 px (-2: never refuse)."),
        click.option("--min-ground-gap", type=float, default=RegisterOptions.min_ground_gap, show_default=True,
                     help="Clouds with colour or intensity: refuse a pose whose view fits the photo within this "
                     "(correlation) of its fit with the camera moved up to 3 m along the ground, as repeating "
                     "tiles do (-2: never refuse)."),
        device_option,
    ]):
        f = opt(f)
    return f


@cli.command()
@click.option("--image", required=True, type=click.Path(dir_okay=False), help="The camera's photo.")
@click.option("--cloud", required=True, type=click.Path(dir_okay=False), help="Point cloud file.")
@click.option("--camera", required=True, type=click.Path(dir_okay=False), help="Intrinsics (camera.json, YAML).")
@click.option("--position", metavar="X,Y,Z", help="Rough camera position in the cloud's frame (m).")
@click.option("--init-pose", type=click.Path(dir_okay=False), help="Start from this pose file: no initial guess.")
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Output folder.")
@registration_options
def register(image, cloud, camera, position, init_pose, out, device, **registration) -> None:
    """Find the camera's pose in the cloud: DIR/result.json, overlay.png, compare.png. Exit 1 if not registered."""
    from roadreg.pipeline import parse_position, register_files

    pos = parse_position(position) if position is not None else None
    opts = register_options(**registration)
    run = register_files(image, cloud, camera, pos, out, opts, device, init_pose)
    r = run.result
    if r["success"]:
        c = r["camera_centre"]
        q = r["quality"]
        margin = f", {q['similarity_margin']:+.3f} over the photo shifted" if "similarity_margin" in q else ""
        click.echo(f"registered ({q['stage']} pose, local NCC {q['similarity']:.3f}{margin}): camera centre "
                   f"{c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f} in {r['timings_s']['total']:.1f} s")
        if q.get("note"):
            click.echo(f"note: {q['note']}")
    else:
        click.echo(f"not registered: {r['reason']}", err=True)
    click.echo(f"wrote {', '.join(str(p) for p in run.paths)}")
    sys.exit(EXIT_OK if r["success"] else EXIT_FAILED)


@cli.command()
@click.argument("manifest", type=click.Path(dir_okay=False))
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Output folder (one subfolder per camera).")
@click.option("--force", is_flag=True, help="Register again cameras that have a result for the same inputs.")
@registration_options
def batch(manifest, out, force, device, **registration) -> None:
    """Register every camera of MANIFEST against its one cloud (read once); resumable. Exit 1 if any failed."""
    from roadreg.pipeline import read_manifest, run_batch

    opts = register_options(**registration)
    n = len(read_manifest(manifest).jobs)
    with click.progressbar(length=n, label="registering", file=sys.stderr) as bar:
        rows = run_batch(manifest, out, opts, device, force, on_camera=lambda name, status: bar.update(1))
    width = max(len(r["name"]) for r in rows)
    for r in rows:
        click.echo(f"{r['name']:<{width}}  {r['status']:<14}  {r['reason'] or r['stage']}")
    ok = sum(r["success"] for r in rows)
    click.echo(f"{ok} of {len(rows)} cameras registered; summary in {out}/summary.csv")
    sys.exit(EXIT_OK if ok == len(rows) else EXIT_FAILED)


@cli.command()
@click.option("--result", required=True, type=click.Path(dir_okay=False), help="result.json (or any pose file).")
@click.option("--gt", required=True, type=click.Path(dir_okay=False), help="Ground-truth pose file.")
@click.option("--scene", type=click.Path(file_okay=False), help="Synthetic scene folder: also cone-pair distances.")
@click.option("--json", "as_json", is_flag=True, help="Print the errors as JSON.")
@device_option
def evaluate(result, gt, scene, as_json, device) -> None:
    """Rotation (deg) and camera-centre (m) errors of RESULT against GT."""
    from roadreg.evaluate import evaluate_files

    e = evaluate_files(result, gt, scene, device)
    if as_json:
        click.echo(json.dumps(e, indent=2))
        return
    click.echo(f"rotation error:  {e['rotation_deg']:.4f} deg (yaw, pitch, roll "
               + ", ".join(f"{v:+.4f}" for v in e["yaw_pitch_roll_deg"]) + " deg)")
    click.echo(f"centre error:    {e['centre_m']:.4f} m (x, y, z " + ", ".join(f"{v:+.4f}" for v in e["centre_xyz_m"]) + " m)")
    c = e.get("cones")
    if c and c["pairs"]:
        click.echo(f"cone pairs:      {c['pairs']} ({c['cones_located']} cones located): ground-distance error max "
                   f"{c['max_pct']:.2f} %, median {c['median_pct']:.2f} %, RMSE {c['rmse_pct']:.2f} %")


@cli.command()
@click.option("--result", required=True, type=click.Path(dir_okay=False), help="result.json (or any pose file).")
@click.option("--cloud", required=True, type=click.Path(dir_okay=False), help="Point cloud file.")
@click.option("--camera", required=True, type=click.Path(dir_okay=False), help="Intrinsics.")
@click.option("--pixel", "pixels", required=True, multiple=True, metavar="U,V", help="Pixel (repeat for more).")
@click.option("--crop-radius", type=float, default=300.0, show_default=True,
              help="Read the cloud within this many m of the camera (0: all of it).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON lines.")
@device_option
def locate(result, cloud, camera, pixels, crop_radius, as_json, device) -> None:
    """The 3D point of the cloud seen through each pixel at the registered pose, and its distance."""
    from roadreg.io import read_camera, read_cloud, read_pose
    from roadreg.locate import locate as locate_pixels
    from roadreg.render import Renderer

    uv = [parse_pixel(p) for p in pixels]
    pose = read_pose(result)
    cam = read_camera(camera)
    data = read_cloud(cloud, crop_centre_world=tuple(pose.centre_world),
                      crop_radius=None if crop_radius == 0 else crop_radius)
    for loc in locate_pixels(Renderer(data, device=device), cam, pose, uv):
        if as_json:
            click.echo(json.dumps({"pixel": list(loc.pixel), "xyz_world": None if loc.xyz_world is None else loc.xyz_world.tolist(),
                                   "distance_m": loc.distance_m, "ground_distance_m": loc.ground_distance_m}))
        elif loc.xyz_world is None:
            click.echo(f"{loc.pixel[0]:g},{loc.pixel[1]:g}: the cloud shows nothing there")
        else:
            x, y, z = loc.xyz_world
            click.echo(f"{loc.pixel[0]:g},{loc.pixel[1]:g}: {x:.3f} {y:.3f} {z:.3f}  distance {loc.distance_m:.2f} m "
                       f"(ground {loc.ground_distance_m:.2f} m)")


def parse_pixel(text: str) -> tuple[float, float]:
    try:
        u, v = (float(t) for t in text.split(","))
    except ValueError:
        u = v = float("nan")
    if not (math.isfinite(u) and math.isfinite(v)):
        raise click.BadParameter(f"expected two finite numbers U,V, got {text!r}", param_hint="--pixel")
    return u, v


@cli.command()
@click.option("--preset", required=True, metavar="NAME", help="intersection, straight-road, campus, parking-lot, plaza or low-texture.")
@click.option("--seed", default=0, show_default=True, type=int, help="Same seed, same scene (byte for byte).")
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Scene folder to write.")
@click.option("--size", default="1280x720", show_default=True, metavar="WxH", help="Photo size, up to 3840x2160.")
@click.option("--points", default=1_000_000, show_default=True, type=int, help="Survey points.")
@click.option("--half-extent", default=50.0, show_default=True, type=float, help="Surveyed square half side (m).")
@click.option("--cones", default=6, show_default=True, type=int, help="Traffic cones (ground-truth points) in the photo.")
@click.option("--no-distortion", is_flag=True, help="A camera without lens distortion.")
@device_option
def synth(preset, seed, out, size, points, half_extent, cones, no_distortion, device) -> None:
    """Generate a synthetic roadside scene with exact ground truth (cloud, photo, camera, pose, cones)."""
    from roadreg.synth import SynthOptions, make_scene

    width, height = parse_size(size)
    opts = SynthOptions(width=width, height=height, points=points, half_extent=half_extent, cones=cones,
                        distortion=not no_distortion, device=device or "cpu")
    paths = make_scene(preset, seed, out, opts)
    click.echo(f"wrote {preset} seed {seed} to {out}: " + ", ".join(p.name for p in paths.values()))


def parse_size(text: str) -> tuple[int, int]:
    """'WxH' -> (W, H); a usage error otherwise."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"expected WxH, e.g. 1280x720, got {text!r}", param_hint="--size") from None
    return w, h


def main() -> None:
    cli(prog_name="roadreg")
