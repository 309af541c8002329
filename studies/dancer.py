"""Study ``dancer``: show a dancer reference (built-in, or a BVH / ASF+AMC clip).

``python -m studies.dancer [--reference PATH] [--asf PATH] [--fps F] --out DIR``
writes ``strip.png`` (the projected ten-point figure), ``dancer.html`` (meshcat: the
3-D skeleton beside its projection) and ``summary.json``.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from workbench.builtin_dancer import builtin_dancer, builtin_dancer_motion
from workbench.coronal import CoronalProjection
from workbench.dancer_reference import load_clip, load_motion
from workbench.errors import StudyError
from workbench.marker_trajectory import MarkerTrajectory
from workbench.study_output import study_output_dir, write_json


@dataclass(frozen=True)
class DancerStudy:
    """Configuration: the clip (None = built-in dancer), its ASF, frame rate override, projection."""

    reference: str | None = None
    asf: str | None = None
    fps: float | None = None
    heading: str = "follow"
    remove_travel: bool = True
    html_max_frames: int = 180


def figure_height_m(trajectory: MarkerTrajectory) -> float:
    """Median over frames of the head point's height above the lower foot point (m)."""
    z = trajectory.points[:, :, 1]
    height = z[:, 0] - np.minimum(z[:, 8], z[:, 9])
    return float(np.nanmedian(height))


def run(config: DancerStudy, out: str | Path) -> dict:
    if config.reference is None:
        if config.asf is not None:
            raise StudyError("--asf given without --reference")
        motion, trajectory = builtin_dancer_motion(), builtin_dancer()
    else:
        motion = load_motion(config.reference, asf=config.asf, fps=config.fps)
        projection = CoronalProjection(heading=config.heading, remove_travel=config.remove_travel)
        trajectory = load_clip(config.reference, asf=config.asf, fps=config.fps, projection=projection)
    # plotting and meshcat are imported here so the maths modules never pull them in
    from workbench.dancer_meshcat import write_meshcat_html
    from workbench.dancer_plot import plot_strip

    summary = {
        "source": trajectory.source,
        "frames": trajectory.frames,
        "fps": motion.fps,
        "duration_seconds": trajectory.duration,
        "figure_height_m": figure_height_m(trajectory),
        "nan_fraction": trajectory.nan_fraction,
        "acknowledgement": trajectory.acknowledgement,
        "config": asdict(config),
    }
    with study_output_dir(out) as tmp:
        plot_strip(trajectory, tmp / "strip.png")
        write_meshcat_html(motion, trajectory, tmp / "dancer.html", max_frames=config.html_max_frames)
        write_json(tmp / "summary.json", summary)
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studies.dancer", description=__doc__.splitlines()[0])
    parser.add_argument("--reference", help=".bvh or .amc clip (default: the built-in dancer)")
    parser.add_argument("--asf", help="ASF skeleton for an .amc clip")
    parser.add_argument("--fps", type=float, help="frame rate (AMC default 120; overrides a BVH's Frame Time)")
    parser.add_argument("--heading", choices=("follow", "fixed"), default="follow", help="coronal plane (default follow)")
    parser.add_argument("--keep-travel", action="store_true", help="keep the root's travel across the floor")
    parser.add_argument("--out", required=True, help="output folder")
    args = parser.parse_args(argv)
    config = DancerStudy(args.reference, args.asf, args.fps, args.heading, not args.keep_travel)
    summary = run(config, args.out)
    print(
        f"dancer: {summary['frames']} frames at {summary['fps']:.4g} fps, {summary['duration_seconds']:.2f} s, "
        f"figure height {summary['figure_height_m']:.3f} m -> {args.out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
