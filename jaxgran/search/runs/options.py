"""The command line of the search scripts (experiments/paper/run_nsga2.py, run_random_search.py,
experiments/studies/run_relax.py): the options they share, each written once, and the one rule that
turns parsed options into a search's settings.

Every option of a search script sets the setting of its name in the search's `default_config`
(`--bit-flip` sets `bit_flip`), but `--set`, which sets `scene`, and `--out`, the run folder; so a
script adds its own options (`parser`) and names its search (`main`), nothing else.
"""

from __future__ import annotations

import argparse
import pathlib
from typing import Callable

import jaxgran
from jaxgran.cli import parse_assignments
from jaxgran.search import confirm
from jaxgran.search.runs import run_folder


def parser(description: str, defaults: dict, plain: tuple = (), confirms: str | None = None) -> argparse.ArgumentParser:
    """A search script's command line (its `description`, the script's docstring, shown as written)
    with the options it shares with the others, their defaults those of `defaults` (the search's
    `default_config()`): `--seed`, and one option for each setting named in `plain`, of its default's
    type and value (`bit_flip`: `--bit-flip`, a float, 0.05); where the settings have a `preset`,
    `--preset` and `--dtype` (default: the preset's), else `--dtype` (default the settings'); `--set`
    where they have a `scene`; where `confirms` names what the confirmation re-measures, `--confirm`,
    then `--confirm-seed` and `--confirm-adaptive` where the settings have them; `--out`."""
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    for name in ("seed", *plain):
        parser.add_argument(f"--{name.replace('_', '-')}", type=type(defaults[name]), default=defaults[name])
    if "preset" in defaults:
        parser.add_argument("--preset", default=defaults["preset"], choices=sorted(jaxgran.PRESETS))
        parser.add_argument("--dtype", default=None, choices=["float64", "float32"],
                            help="float type (default: the preset's, float32 in fast and float64 otherwise)")
    else:
        parser.add_argument("--dtype", default=defaults["dtype"], choices=["float64", "float32"])
    if "scene" in defaults:
        parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                            help="change a Scene field, as in `python -m jaxgran evaluate`")
    if confirms is not None:
        parser.add_argument("--confirm", type=int, default=defaults["confirm"],
                            help=f"fresh replicas that re-measure {confirms} (default {defaults['confirm']})")
        if "confirm_seed" in defaults:
            parser.add_argument("--confirm-seed", type=int, default=None,
                                help=f"their seed (default: --seed + {confirm.SEED_OFFSET})")
        if "confirm_adaptive" in defaults:
            parser.add_argument("--confirm-adaptive", default=None, choices=[a for a in confirm.ADAPTIVE if a],
                                help=f"all --confirm replicas only for the designs that need them, the others "
                                     f"{confirm.FEW}, decided by {confirm.FEW} replicas' spread or by one tangent run "
                                     "per case (default: every design all)")
    parser.add_argument("--out", type=pathlib.Path, default=None)
    return parser


def settings(args: argparse.Namespace, default_config: Callable[..., dict]) -> dict:
    """The settings of parsed options `args`: `default_config` given each option under its name, but
    `--out`, and `--set` as `scene`, its Scene changes checked on the preset's scene (physical where
    the search has no preset: `cli.parse_assignments`). An option that names no setting is refused
    there, as an unknown setting."""
    given = {k: v for k, v in vars(args).items() if k not in ("out", "set")}
    if "set" in vars(args):
        given["scene"] = parse_assignments(jaxgran.preset(given.get("preset", "physical")), args.set)
    return default_config(**given)


def main(parser: argparse.ArgumentParser, default_config: Callable[..., dict],
         run: Callable[[pathlib.Path, dict], dict], name: str) -> int:
    """A search script's `main`: parse the command line, then run the search of its settings
    (`settings`) in `--out` (`run_folder.command`: by default `runs/<name>-<date>-<time>`, `name`
    formatted with the options, as `"nsga2-{preset}"`); returns the exit status (2: refused)."""
    args = parser.parse_args()
    return run_folder.command(run, lambda: settings(args, default_config), args.out, name.format(**vars(args)))
