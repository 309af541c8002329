"""Study ``dancer``: show a dancer reference (built-in, or a BVH / ASF+AMC clip).

``python -m studies.dancer [--reference PATH] [--asf PATH] [--fps F] [--heading follow|fixed]
[--no-remove-travel] --out DIR`` writes ``strip.png`` (the projected ten-point figure),
``dancer.html`` (meshcat: the 3-D skeleton beside its projection) and ``summary.json``
(``asf`` names the ASF skeleton an AMC clip was read with, as an absolute path).
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from workbench.errors import InputError
from workbench.mocap.marker_trajectory import MarkerTrajectory
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json

__all__ = ["DancerConfig", "run", "main", "report", "figure_height_m"]


@dataclass(frozen=True)
class DancerConfig:
    """Configuration: the clip (None = built-in dancer), its ASF, frame rate override, projection."""

    reference: str | None = field(
        default=None, metadata=option("a BVH file, or an AMC file with --asf (default: the built-in dancer)")
    )
    asf: str | None = field(default=None, metadata=option("the ASF skeleton of an AMC --reference"))
    fps: float | None = field(
        default=None,
        metadata=option("frame rate of the clip (AMC default 120; overrides a BVH's Frame Time)", unit="Hz", above=0.0),
    )
    heading: str = field(
        default="follow",
        metadata=option(
            "coronal plane of a clip: follow the pelvis's heading, or fixed at the clip's mean heading",
            choices=("follow", "fixed"),
        ),
    )
    remove_travel: bool = field(
        default=True,
        metadata=option("subtract a clip's smoothed pelvis travel across the floor (--no-remove-travel keeps it)"),
    )
    html_max_frames: int = field(default=180, metadata=option("at most this many frames in dancer.html", minimum=1))

    @classmethod
    def quick(cls) -> DancerConfig:
        """The defaults: the study is test-sized already (about a second on the built-in dancer)."""
        return cls()

    def check(self) -> None:
        if self.reference is None:
            if self.asf is not None:
                raise InputError("--asf given without --reference")
            if self.fps is not None:
                raise InputError("--fps given without --reference (the built-in dancer is 60 fps)")
            # The built-in dancer is drawn in her own plane (fixed heading, travel kept): the projection
            # options are for a clip, and are refused rather than ignored.
            if self.heading != "follow":
                raise InputError(
                    f"--heading {self.heading} given without --reference: the built-in dancer has her own fixed plane"
                )
            if not self.remove_travel:
                raise InputError(
                    "--no-remove-travel given without --reference: the built-in dancer has her own fixed plane"
                )
            return
        suffix = Path(self.reference).suffix.lower()
        if suffix == ".amc" and self.asf is None:
            raise InputError(f"--reference {self.reference} is an AMC motion: name its skeleton with --asf PATH")
        if suffix == ".bvh" and self.asf is not None:
            raise InputError(f"--asf given with a BVH --reference ({self.reference}), which carries its own skeleton")


def figure_height_m(trajectory: MarkerTrajectory) -> float:
    """Median over frames of the head point's height above the lower foot point (m)."""
    z = trajectory.points[:, :, 1]
    height = z[:, 0] - np.minimum(z[:, 8], z[:, 9])
    return float(np.nanmedian(height))


def run(config: DancerConfig, out: str | Path) -> dict:
    """Read the clip; write ``strip.png``, ``dancer.html`` and ``summary.json`` into ``out``."""
    validate_config(config)
    check_output_folder(out)
    from workbench.mocap.builtin import builtin_dancer, builtin_dancer_motion
    from workbench.mocap.coronal import CoronalProjection
    from workbench.mocap.dancer_reference import load_clip, load_motion

    if config.reference is None:
        motion, trajectory = builtin_dancer_motion(), builtin_dancer()
    else:
        motion = load_motion(config.reference, asf=config.asf, fps=config.fps)
        projection = CoronalProjection(heading=config.heading, remove_travel=config.remove_travel)
        trajectory = load_clip(config.reference, asf=config.asf, fps=config.fps, projection=projection)
    # plotting and meshcat are imported here so the maths modules never pull them in
    from workbench.plots.dancer import plot_strip
    from workbench.plots.meshcat_dancer import write_meshcat_html

    summary = {
        "source": trajectory.source,
        # the ASF skeleton an AMC was read with (absolute path); None for a BVH or the built-in dancer
        "asf": getattr(trajectory, "asf", None),
        "frames": trajectory.frames,
        "fps": motion.fps,
        "duration_seconds": trajectory.duration,
        "figure_height_m": figure_height_m(trajectory),
        "nan_fraction": trajectory.nan_fraction,
        "acknowledgement": trajectory.acknowledgement,
        "config": asdict(config),
    }
    with study_output_dir(out, "dancer") as folder:
        plot_strip(trajectory, folder / "strip.png")
        write_meshcat_html(motion, trajectory, folder / "dancer.html", max_frames=config.html_max_frames)
        write_json(folder / "summary.json", summary)
    return summary


def report(summary: dict, out) -> str:
    skeleton = f" (skeleton {summary['asf']})" if summary["asf"] else ""
    return (
        f"dancer: {summary['frames']} frames at {summary['fps']:.4g} fps, {summary['duration_seconds']:.2f} s, "
        f"figure height {summary['figure_height_m']:.3f} m{skeleton} -> {out}"
    )


def main(argv: list[str] | None = None) -> int:
    return study_main("studies.dancer", DancerConfig, run, argv, report=report, description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
