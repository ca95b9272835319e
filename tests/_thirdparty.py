"""A third-party-style plant FMU for the tests (issue 15 §5): the arm as another tool would give it.

``ThirdPartyArm`` is nfexp's plant behind the conventions a Modelica MultiBody arm uses, under
its own names, none of ours:

* the shoulder angle ``joint.q1`` from the vertical (q1 - 90 deg) and the elbow's *relative*
  angle ``joint.q2rel`` = q2 - q1, both in degrees; their rates ``joint.w1``, ``joint.w2rel`` in deg/s;
* motor torques ``motor.tau1``, ``motor.tau2`` (and ``load.tau1``, ``load.tau2`` for the
  disturbances): our generalised forces are u1 = tau1 - tau2, u2 = tau2;
* the contact force ``contact.Fn`` in newtons, positive pulling: Fn = -2 R lam;
* its initial state ``arm.q1_start`` .. ``arm.w2rel_start`` in the same convention, its
  parameters ``arm.l1``, ``arm.R``, ``arm.a1`` .. (our names behind an ``arm.`` prefix).

The C wrapper (WRAPPER) includes fmu/plant.c with its model_* functions renamed and converts at
the boundary only, so the arm is ours and the conventions are theirs; the master knows it only
through the ``cosim.plant`` mapping (experiments/third-party-plant.yaml).
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

WRAPPER = r"""/* ThirdPartyArm (tests/_thirdparty.py): nfexp's plant in another tool's conventions. */
#include <stdlib.h>
#include <string.h>
#include "config.h"

#undef model_new
#undef model_free
#undef model_real
#undef model_int
#undef model_parameters_changed
#undef model_inputs_changed
#undef model_initialize
#undef model_update
#undef model_do_step
#undef model_state_size
#undef model_state_get
#undef model_state_set
#define model_new inner_model_new
#define model_free inner_model_free
#define model_real inner_model_real
#define model_int inner_model_int
#define model_parameters_changed inner_model_parameters_changed
#define model_inputs_changed inner_model_inputs_changed
#define model_initialize inner_model_initialize
#define model_update inner_model_update
#define model_do_step inner_model_do_step
#define model_state_size inner_model_state_size
#define model_state_get inner_model_state_get
#define model_state_set inner_model_state_set
Model *inner_model_new(model_log_fn log, void *env);
void inner_model_free(Model *m);
double *inner_model_real(Model *m, int kind, int index);
int *inner_model_int(Model *m, int kind, int index);
void inner_model_parameters_changed(Model *m);
void inner_model_inputs_changed(Model *m);
int inner_model_initialize(Model *m, double t0);
int inner_model_update(Model *m);
int inner_model_do_step(Model *m, double t, double h);
size_t inner_model_state_size(void);
void inner_model_state_get(const Model *m, void *buf);
void inner_model_state_set(Model *m, const void *buf);
#include "plant.c"

/* the functions the FMI glue calls, under this model's prefix again (as model.h names them) */
#undef model_new
#define model_new NFEXP_JOIN(MODEL_PREFIX, model_new)
#undef model_free
#define model_free NFEXP_JOIN(MODEL_PREFIX, model_free)
#undef model_real
#define model_real NFEXP_JOIN(MODEL_PREFIX, model_real)
#undef model_int
#define model_int NFEXP_JOIN(MODEL_PREFIX, model_int)
#undef model_parameters_changed
#define model_parameters_changed NFEXP_JOIN(MODEL_PREFIX, model_parameters_changed)
#undef model_inputs_changed
#define model_inputs_changed NFEXP_JOIN(MODEL_PREFIX, model_inputs_changed)
#undef model_initialize
#define model_initialize NFEXP_JOIN(MODEL_PREFIX, model_initialize)
#undef model_update
#define model_update NFEXP_JOIN(MODEL_PREFIX, model_update)
#undef model_do_step
#define model_do_step NFEXP_JOIN(MODEL_PREFIX, model_do_step)
#undef model_state_size
#define model_state_size NFEXP_JOIN(MODEL_PREFIX, model_state_size)
#undef model_state_get
#define model_state_get NFEXP_JOIN(MODEL_PREFIX, model_state_get)
#undef model_state_set
#define model_state_set NFEXP_JOIN(MODEL_PREFIX, model_state_set)

#define DEG (180.0 / M_PI)

typedef struct {
    Model *in;        /* the arm, in nfexp's conventions */
    double tin[4];    /* motor.tau1, motor.tau2, load.tau1, load.tau2 [N m] */
    double tout[5];   /* joint.q1, joint.q2rel [deg], joint.w1, joint.w2rel [deg/s], contact.Fn [N] */
    double tstart[4]; /* arm.q1_start, arm.q2rel_start [deg], arm.w1_start, arm.w2rel_start [deg/s] */
} Their;

static Their *W(Model *m) { return (Their *)(void *)m; }

static void inputs_in(Their *w)
{
    *inner_model_real(w->in, KIND_INPUT, PI_u1) = w->tin[0] - w->tin[1];
    *inner_model_real(w->in, KIND_INPUT, PI_u2) = w->tin[1];
    *inner_model_real(w->in, KIND_INPUT, PI_tau_d1) = w->tin[2] - w->tin[3];
    *inner_model_real(w->in, KIND_INPUT, PI_tau_d2) = w->tin[3];
    inner_model_inputs_changed(w->in);
}

static void outputs_out(Their *w)
{
    const double *y = inner_model_real(w->in, KIND_OUTPUT, 0);
    double R = *inner_model_real(w->in, KIND_PARAM, PP_R);
    w->tout[0] = y[PO_q1] * DEG - 90.0;
    w->tout[1] = (y[PO_q2] - y[PO_q1]) * DEG;
    w->tout[2] = y[PO_dq1] * DEG;
    w->tout[3] = (y[PO_dq2] - y[PO_dq1]) * DEG;
    w->tout[4] = -2.0 * R * y[PO_lam];
}

Model *model_new(model_log_fn log, void *env)
{
    Their *w = (Their *)calloc(1, sizeof(Their));
    if (!w)
        return NULL;
    w->in = inner_model_new(log, env);
    if (!w->in) {
        free(w);
        return NULL;
    }
    return (Model *)(void *)w;
}

void model_free(Model *m)
{
    if (!m)
        return;
    inner_model_free(W(m)->in);
    free(W(m));
}

double *model_real(Model *m, int kind, int index)
{
    Their *w = W(m);
    switch (kind) {
    case KIND_INPUT: return index < 4 ? &w->tin[index] : NULL;
    case KIND_OUTPUT: return index < 5 ? &w->tout[index] : NULL;
    case KIND_START: return index < 4 ? &w->tstart[index] : NULL;
    default: return inner_model_real(w->in, kind, index);
    }
}

int *model_int(Model *m, int kind, int index) { return inner_model_int(W(m)->in, kind, index); }
void model_parameters_changed(Model *m) { inner_model_parameters_changed(W(m)->in); }
void model_inputs_changed(Model *m) { inputs_in(W(m)); }

int model_initialize(Model *m, double t0)
{
    Their *w = W(m);
    double *x0 = inner_model_real(w->in, KIND_START, 0);
    x0[0] = (w->tstart[0] + 90.0) / DEG;
    x0[1] = x0[0] + w->tstart[1] / DEG;
    x0[2] = w->tstart[2] / DEG;
    x0[3] = x0[2] + w->tstart[3] / DEG;
    inputs_in(w);
    if (inner_model_initialize(w->in, t0))
        return 1;
    outputs_out(w);
    return 0;
}

int model_update(Model *m)
{
    Their *w = W(m);
    inputs_in(w);
    if (inner_model_update(w->in))
        return 1;
    outputs_out(w);
    return 0;
}

int model_do_step(Model *m, double t, double h)
{
    inputs_in(W(m));
    return inner_model_do_step(W(m)->in, t, h);
}

size_t model_state_size(void) { return sizeof(Their) + inner_model_state_size(); }

void model_state_get(const Model *m, void *buf)
{
    const Their *w = (const Their *)(const void *)m;
    memcpy(buf, w, sizeof *w);
    inner_model_state_get(w->in, (char *)buf + sizeof *w);
}

void model_state_set(Model *m, const void *buf)
{
    Their *w = W(m);
    Model *keep = w->in;
    memcpy(w, buf, sizeof *w);
    w->in = keep;
    inner_model_state_set(keep, (const char *)buf + sizeof *w);
}
"""

INPUTS = {"u1": "motor.tau1", "u2": "motor.tau2", "tau_d1": "load.tau1", "tau_d2": "load.tau2"}
OUTPUTS = {"q1": ("joint.q1", "deg"), "q2": ("joint.q2rel", "deg"), "dq1": ("joint.w1", "deg/s"),
           "dq2": ("joint.w2rel", "deg/s"), "lam": ("contact.Fn", "N")}
STARTS = {"q1": ("arm.q1_start", "deg"), "q2": ("arm.q2rel_start", "deg"), "dq1": ("arm.w1_start", "deg/s"),
          "dq2": ("arm.w2rel_start", "deg/s")}


def their_start(xp0) -> dict[str, float]:
    """Our initial state in their convention (what a user of that tool would type)."""
    q1, q2, dq1, dq2 = (float(x) for x in xp0)
    d = 180.0 / math.pi
    return {"q1": q1 * d - 90.0, "q2": (q2 - q1) * d, "dq1": dq1 * d, "dq2": (dq2 - dq1) * d}


def build_third_party(exp, out: Path, build: Path) -> Path:
    """ThirdPartyArm.fmu (FMI 2 co-simulation, this machine's binary) of a resolved experiment's arm."""
    from nfexp.prepare import pack
    from nfexp.fmu.compile import compile_library, host_platform, write_sources, write_zip
    from nfexp.fmu.describe import model_description
    from nfexp.fmu.interface import FmuVar, ModelSpec, _token, plant_spec

    spec = plant_spec(exp, pack(exp), kinds=("cs",))          # their arm: co-simulation only
    start = their_start(pack(exp).plant.xp0)
    vars_: list[FmuVar] = []

    def add(v: FmuVar, **kw):
        vars_.append(dataclasses.replace(v, vr=len(vars_), **kw))

    for v in spec.vars:
        o = v.ours or v.name
        if v.causality == "input":
            add(v, name=INPUTS[o], description=f"motor torque ({o} in nfexp's generalised forces)")
        elif v.causality == "output":
            if o in OUTPUTS:
                name, unit = OUTPUTS[o]
                add(v, name=name, unit="" if unit.startswith("deg") else unit, index=list(OUTPUTS).index(o),
                    depends=tuple(INPUTS.values()), description=f"their {name} [{unit}]")
        elif v.kind == "START":
            name, unit = STARTS[o[:-2]]
            add(v, name=name, unit="", start=start[o[:-2]], description=f"initial {name[4:-6]} [{unit}]")
        elif v.kind in ("PARAM", "SEG") and "." not in v.name:
            add(v, name=f"arm.{v.name}")
        else:
            add(v)
    # the outputs in their own order (the slots 0..4 of the wrapper)
    spec2 = ModelSpec("plant", "ThirdPartyArm", "a two-link arm on a circle, in another tool's conventions", vars_,
                      spec.sizes, None, experiment=spec.experiment)
    spec2.token = _token(spec2.identifier, vars_, spec2.sizes, None)
    build.mkdir(parents=True, exist_ok=True)
    (build / "modelDescription.xml").write_text(model_description(spec2, 2))
    src = build / "sources"
    cfiles = write_sources(spec2, 2, src)
    (src / "their_arm.c").write_text(WRAPPER)
    plat = host_platform()
    lib = build / "binaries" / plat.folder(2) / ("ThirdPartyArm" + plat.suffix)
    lib.parent.mkdir(parents=True, exist_ok=True)
    compile_library(src, [c for c in cfiles if c != "plant.c"] + ["their_arm.c"], lib, extra=("-Werror",))
    write_zip(out, [(p.relative_to(build).as_posix(), p.read_bytes()) for p in sorted(build.rglob("*"))
                    if p.is_file() and "sources" not in p.parts])
    return out
