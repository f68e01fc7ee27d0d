"""`roadreg` command group: exit 0 done, 1 could not register, 2 bad input or usage."""
from __future__ import annotations

import json
import logging
import sys

import click

from roadreg import __version__
from roadreg.errors import RoadregError
from roadreg.render.renderer import RenderOptions
from roadreg.render.values import APPEARANCES

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class RoadregGroup(click.Group):
    """Turns RoadregError into one line on stderr and exit status 2 (no traceback)."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except RoadregError as exc:
            click.echo(f"roadreg: error: {exc}", err=True)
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
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)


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
@click.option("--appearance", type=click.Choice(APPEARANCES), default="auto", show_default=True)
@click.option("--scale", type=float, default=1.0, show_default=True, help="Render at this fraction of the resolution.")
@click.option("--crop-radius", type=float, default=None, help="Read only points within this many m of the camera.")
@device_option
def render(cloud, camera, pose, out, xyz_out, mode, radius, xi, appearance, scale, crop_radius, device) -> None:
    """Render a photorealistic view of CLOUD at POSE (and, with --xyz-out, the 3D point of every pixel)."""
    from roadreg.render.files import render_files

    opts = RenderOptions(mode=mode, radius=radius, xi=xi, appearance=appearance, scale=scale)
    result = render_files(cloud, camera, pose, out, xyz_out, opts, device, crop_radius)
    click.echo(f"wrote {out} ({result.camera.width}x{result.camera.height}, {result.valid.mean():.1%} of pixels rendered)")


@cli.command()
@click.option("--out", default="roadreg-demo", show_default=True, type=click.Path(file_okay=False), help="Output folder.")
@device_option
def demo(out: str, device: str | None) -> None:
    """Run roadreg on its packaged street scene (today: load and render; registration follows)."""
    from roadreg.demo import run_demo

    s = run_demo(out, device)
    click.echo(f"loaded {s['points']} points in {s['load_s']:.2f} s; rendered {s['image'][0]}x{s['image'][1]} on "
               f"{s['device']} in {s['render_s']:.2f} s ({s['rendered_fraction']:.0%} of pixels)")
    click.echo(f"wrote {s['view']}")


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
