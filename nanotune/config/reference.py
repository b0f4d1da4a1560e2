"""The configuration reference, generated from the schema's field descriptions.

``python -m nanotune.config.reference > docs/configuration.md`` writes it;
``tests/test_docs.py`` fails when the committed file is stale.
"""

from __future__ import annotations

import types
import typing

from pydantic import BaseModel

from nanotune.config import schema

HEADER = """# Configuration reference

Generated from the schema (`nanotune/config/schema.py`) by
`python -m nanotune.config.reference > docs/configuration.md`; do not edit by hand.
All values are SI. Unknown keys are rejected; numbers must be finite numbers (not booleans or
strings). A parameter written as `{value, vary, min, max}` is tuned by `optimize` or `fit`.

State order of the `vca_stage` plant (the order of `q` and `qn`): `eddy_current`
`[x_dot, x, i_L', u_c', u_cs', dPhi_e/dt, Phi_e]`; `constant_inductance`
`[x_dot, x, i_L', u_c', u_cs', i_vca]`; `q` has one more entry, the integrator `z_I`.
Outputs `[x, i_vca]` (m, A); `rn` weighs them in that order.
"""


def _models(ann) -> list[type[BaseModel]]:
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return [ann]
    return [m for a in typing.get_args(ann) for m in _models(a)]


def _type(ann) -> str:
    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _type(typing.get_args(ann)[0])
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type(a) for a in typing.get_args(ann) if a is not type(None))
    if origin is typing.Literal:
        return " \\| ".join(f"`{a}`" for a in typing.get_args(ann))
    if origin in (tuple, list):
        args = [a for a in typing.get_args(ann) if a is not Ellipsis]
        return f"list of {_type(args[0])}" if args else "list"
    if origin is dict:
        return f"mapping of {_type(typing.get_args(ann)[1])}"
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return f"[{ann.__name__}](#{ann.__name__.lower()})"
    return getattr(ann, "__name__", str(ann))


def reference() -> str:
    """The whole configuration reference as Markdown."""
    seen: list[type[BaseModel]] = []
    todo = [schema.Config]
    while todo:
        m = todo.pop(0)
        if m in seen:
            continue
        seen.append(m)
        for f in m.model_fields.values():
            todo += [x for x in _models(f.annotation) if x not in seen]
    out = [HEADER]
    for m in seen:
        doc = (m.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
        out.append(f"\n## {m.__name__}\n\n{doc}\n\n| key | type | default | meaning |\n|---|---|---|---|")
        for name, f in m.model_fields.items():
            if f.is_required():
                default = "required"
            elif f.default_factory is not None:  # a factory's value, not pydantic's PydanticUndefined
                value = f.default_factory()
                default = "(defaults)" if isinstance(value, BaseModel) else f"`{value!r}`"
            else:
                default = f"`{f.default!r}`" if not isinstance(f.default, BaseModel) else "(defaults)"
            key = f.alias or name  # the key a config writes (``from``, not the attribute ``from_file``)
            out.append(f"| `{key}` | {_type(f.annotation)} | {default} | {f.description or ''} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":  # pragma: no cover
    print(reference(), end="")
