"""Options shared by the commands that run simulations."""

from __future__ import annotations

import argparse

from ..config import RunConfig, parse_sets, resolve
from ..plants import PLANT_NAMES
from ..scenarios import PRESETS


def add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plant", choices=PLANT_NAMES, default=None, help="analytic model (RK4) or MuJoCo twin (default: analytic)")
    p.add_argument("--controller", default=None, help="controller name (default: none)")
    p.add_argument("--scenario", default=None, help=f"disturbances: {', '.join(PRESETS)} (default: none)")
    p.add_argument("--design", default=None, help="named design of the controller's parameters (default: default)")
    p.add_argument("--mass-scale", type=str, default=None, help="true M and m = nominal times F (default 1)")
    p.add_argument("--duration", type=str, default=None, help="simulated time [s] (default 20)")
    p.add_argument("--dt", type=str, default=None, help="time step [s] (default 0.001)")
    p.add_argument("--x0", type=str, default=None, help="initial state y,ydot,theta,thetadot (default 0,0,0.1,0)")
    p.add_argument("--yd", type=str, default=None, help="target position [m] (default 2)")
    p.add_argument("--seed", type=str, default=None, help="seed of the run's random generator (default 0)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override any parameter by name (applied last)")
    p.add_argument("--config", default=None, metavar="FILE.toml", help="TOML file with run keys and a [params] table")


def config_from_args(args: argparse.Namespace) -> RunConfig:
    return resolve(
        plant=args.plant, controller=args.controller, scenario=args.scenario, design=args.design,
        x0=args.x0,
        run_values={"mass_scale": args.mass_scale, "duration": args.duration, "dt": args.dt, "yd": args.yd,
                    "seed": args.seed},
        config_file=args.config, sets=parse_sets(args.set), force=getattr(args, "force", False),
    )
