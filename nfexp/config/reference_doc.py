"""The config reference: every field, its type, default, unit and meaning, as a Markdown table.

``nfexp schema --markdown`` prints it and the manual (docs/config.md) carries it (kept equal by a test).
"""
from __future__ import annotations

import re
import typing

from pydantic import BaseModel

from .errors import short
from .schema import Experiment, ForceNoise, ParameterChange, Payload, TorqueNoise, TorqueSine, TorqueStep

def schema_markdown() -> str:
    """The config reference as a Markdown table (one row per field, nested paths)."""
    rows = ["| key | type | default | unit | meaning |", "|---|---|---|---|---|"]

    def typename(ann) -> str:
        s = str(ann).replace("typing.", "").replace("nfexp.config.schema.", "")
        s = re.sub(r"Annotated\[(.*), FieldInfo\([^()]*\)\]", r"\1", s)
        s = s.replace("<class '", "").replace("'>", "")
        s = s.replace("NoneType", "null")
        return s.replace("|", "\\|")

    def walk(model: type[BaseModel], prefix: str):
        for name, fld in model.model_fields.items():
            path = f"{prefix}{name}"
            ann = fld.annotation
            sub = _model_of(ann)
            extra = fld.json_schema_extra or {}
            unit = extra.get("unit", "") if isinstance(extra, dict) else ""
            if fld.default_factory is not None:
                try:
                    dv = fld.default_factory()
                    default = "see below" if isinstance(dv, BaseModel) else short(dv)
                except TypeError:
                    default = ""
            elif fld.is_required():
                default = "required"
            else:
                default = short(fld.default)
            if sub is not None and not _is_list(ann):
                rows.append(f"| **{path}** | section | | | {fld.description or ''} |")
                walk(sub, path + ".")
            else:
                desc = (fld.description or "").replace("|", "\\|")
                rows.append(f"| `{path}` | {typename(ann)} | {default} | {unit} | {desc} |")
                if sub is not None and len(_models_of(ann)) == 1:  # a union of events has its own table
                    walk(sub, path + "[i].")

    walk(Experiment, "")
    rows.append("")
    rows.append("Disturbance events (`disturbances[i]`, chosen by `type`):")
    rows.append("")
    rows.append("| type | key | default | unit | meaning |")
    rows.append("|---|---|---|---|---|")
    for cls in (TorqueStep, TorqueSine, TorqueNoise, ForceNoise, Payload, ParameterChange):
        for name, fld in cls.model_fields.items():
            if name == "type":
                continue
            extra = fld.json_schema_extra or {}
            unit = extra.get("unit", "") if isinstance(extra, dict) else ""
            default = "required" if fld.is_required() else short(fld.default)
            rows.append(f"| {cls.model_fields['type'].default} | `{name}` | {default} | {unit} | {fld.description or ''} |")
    return "\n".join(rows) + "\n"


def _is_list(ann) -> bool:
    return "list[" in str(ann) or "tuple[" in str(ann)


def _models_of(ann) -> list:
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return [ann]
    return list(dict.fromkeys(m for a in typing.get_args(ann) for m in _models_of(a)))


def _model_of(ann):
    models = _models_of(ann)
    return models[0] if models else None
