"""What `make regenerate` would change: the current derivation against the expressions
recorded in ``generated/manifest.json``, coefficient by coefficient, decided exactly
(:func:`sbr_codegen.derivation.check.is_zero`)."""

from __future__ import annotations

import json

import sympy as sp

from sbr_codegen.codegen.emit import GENERATED
from sbr_codegen.codegen.models import MODELS
from sbr_codegen.derivation import check
from sbr_codegen.derivation import symbols as S


def changes(only: str | None = None) -> list[dict[str, str]]:
    """Rows {model, item, status (unchanged | changed | added | removed), difference}."""
    manifest = json.loads((GENERATED / "manifest.json").read_text(encoding="utf-8"))
    known = S.PARAMS + S.STATE + S.INPUT + S.DISTURBANCE + S.REFERENCE + S.GAINS
    local = {s.name: s for s in known}
    rows = []
    for name, model in MODELS.items():
        old = manifest["models"].get(name, {}).get("expressions", {})
        new = {f"x_dot[{i}]": e for i, e in enumerate(model.x_dot())}
        new.update(model.coefficients())
        for key in sorted(set(old) | set(new)):
            if only not in (None, key):
                continue
            if key not in new or key not in old:
                rows.append({"model": name, "item": key, "status": "added" if key in new
                             else "removed", "difference": ""})
                continue
            diff = new[key] - sp.sympify(old[key], locals=local)
            same = check.is_zero(diff)
            rows.append({"model": name, "item": key, "status": "unchanged" if same else "changed",
                         "difference": "" if same else str(check.tidy(diff))})
    return rows
