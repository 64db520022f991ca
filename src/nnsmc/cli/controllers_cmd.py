"""``nnsmc controllers``: every registered controller, built-in and plugin, with its parameters."""

from __future__ import annotations

import argparse
from typing import Any

from ..outputs import dumps


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("controllers", help="list every controller (built-in and plugins) and its parameters",
                       description=__doc__)
    p.add_argument("--json", action="store_true", help="one JSON object: controller name -> description")
    p.set_defaults(func=main)


def _jsonable(v: Any) -> Any:
    if callable(v):
        return "depends on the nominal plant"
    if isinstance(v, float) and v != v:
        return None
    if isinstance(v, tuple):
        return list(v)
    return v


def _source(cls: type) -> str:
    import sys

    module = sys.modules.get(cls.__module__)
    return str(getattr(module, "__file__", None) or cls.__module__)


def describe() -> dict[str, dict[str, Any]]:
    """Name -> summary, origin, parameters (default, source, kind, check, doc), designs, compiled law."""
    from ..controllers.registry import BUILTIN, all_controllers
    from ..sweep.batch_controllers import compiled_law_of

    out: dict[str, dict[str, Any]] = {}
    for name, cls in all_controllers().items():
        params = {k: {"default": _jsonable(p.default), "source": p.source, "kind": p.kind, "check": p.check,
                      **({"choices": list(p.choices)} if p.choices else {}), "optional": p.optional, "doc": p.doc}
                  for k, p in cls.PARAMS.items()}
        out[name] = {
            "summary": cls.summary or (cls.__doc__ or "").strip().split("\n")[0],
            "origin": "built-in" if name in BUILTIN else f"plugin {_source(cls)}",
            "class": f"{cls.__module__}.{cls.__qualname__}",
            "stabilising": bool(cls.stabilising),
            "compiled_law": compiled_law_of(name),
            "designs": sorted(cls.DESIGNS),
            "parameters": params,
        }
    return out


def main(args: argparse.Namespace) -> int:
    info = describe()
    if args.json:
        print(dumps(info, indent=1))
        return 0
    for name, d in info.items():
        law = "compiled law (batched sweeps)" if d["compiled_law"] else "Python only (sweeps run it per trial)"
        print(f"{name}  [{d['origin']}; {law}]")
        if d["summary"]:
            print(f"    {d['summary']}")
        for k, p in d["parameters"].items():
            default = p["default"]
            print(f"    {k:14s} = {default!s:<28s} {p['source']:7s} {p['doc']}")
    return 0
