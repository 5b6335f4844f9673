/*
 * The closed loop of tests/firmware, written against omr.h for one instantiation.
 * Included by closed_loop.c once per instantiation with these macros defined:
 *   T, CTRL, FN(name), CONFIG, CONFIG_PAPER, CONFIG_TWEAK(cfg), INPUT, OUTPUT, ALLOC,
 *   WHEELS, MECANUM, STATE_BYTES, NAME(name), LABEL.
 * Every value it computes is written as the 16 hex digits of the bits of the double it
 * converts to exactly (a float widens to a double without loss); crates/omr-ffi/tests/it/
 * c_program.rs runs the same loop through omr-core and writes the same text.
 * Only + - * / on T, in the order the Rust mirror uses: no libm, no FMA contraction.
 */

/* sin and cos of x by their Taylor polynomials (|x| < 2 here): plant and reference only,
 * the same arithmetic as the Rust mirror's `sincos`. */
static void NAME(sincos)(T x, T *s, T *c) {
    T x2 = x * x;
    *s = x * ((T)1.0 + x2 * ((T)(-1.0 / 6.0) + x2 * ((T)(1.0 / 120.0) + x2 * ((T)(-1.0 / 5040.0)
        + x2 * ((T)(1.0 / 362880.0) + x2 * (T)(-1.0 / 39916800.0))))));
    *c = (T)1.0 + x2 * ((T)(-0.5) + x2 * ((T)(1.0 / 24.0) + x2 * ((T)(-1.0 / 720.0)
        + x2 * ((T)(1.0 / 40320.0) + x2 * ((T)(-1.0 / 3628800.0) + x2 * (T)(1.0 / 479001600.0))))));
}

static void NAME(put3)(const T *x) {
    put_real((double)x[0]);
    put_real((double)x[1]);
    put_real((double)x[2]);
}

/* Every field of an output, in the order of the struct. */
static void NAME(emit_out)(const char *label, unsigned long i, const OUTPUT *o) {
    put_str(label);
    put_hex(i);
    NAME(put3)(o->tau);
    NAME(put3)(o->network);
    NAME(put3)(o->feedback);
    NAME(put3)(o->robust);
    NAME(put3)(o->pd);
    NAME(put3)(o->e);
    NAME(put3)(o->de);
    NAME(put3)(o->s);
    NAME(put3)(o->s_b);
    put_real((double)o->w_norm);
    put_real((double)o->dt_used);
    put_hex(o->awake);
    put_hex(o->faults);
    put_end();
}

static void NAME(emit_alloc)(const ALLOC *a) {
    put_str("alloc");
    put_real((double)a->torques[0]);
    put_real((double)a->torques[1]);
    put_real((double)a->torques[2]);
    put_real((double)a->torques[3]);
    NAME(put3)(a->wrench);
    put_real((double)a->scale);
    put_end();
}

static void NAME(emit_status)(const char *label, omr_status s, size_t n) {
    put_str(label);
    put_hex((uint64_t)s);
    put_hex((uint64_t)n);
    put_end();
}

static void NAME(zero_input)(INPUT *in) {
    int j;
    for (j = 0; j < 3; j++) {
        in->q[j] = (T)0.0;
        in->v[j] = (T)0.0;
        in->q_d[j] = (T)0.0;
        in->dq_d[j] = (T)0.0;
        in->ddq_d[j] = (T)0.0;
    }
}

/* Returns 0 when every check the C side can make held (the bit-for-bit comparison is the
 * Rust test's), else a bit per failed check. */
static int NAME(run)(void) {
    static CTRL ctrl;
    static CTRL fresh;
    static uint8_t state[STATE_BYTES + 16];
    CONFIG cfg = CONFIG_PAPER();
    WHEELS wheels;
    const char *field = 0;
    INPUT in;
    OUTPUT out;
    OUTPUT out2;
    ALLOC al;
    omr_status st;
    omr_faults f;
    size_t n = 0;
    size_t m = 0;
    unsigned long k;
    int code = 0;
    const T mass = (T)10.0, inertia = (T)1.0, friction = (T)2.0, dt = (T)0.001;
    const T w = (T)(2.0 * 3.141592653589793 / 10.0), r = (T)0.5;
    T q[3];
    T v[3];

    q[0] = (T)0.1;
    q[1] = (T)(-0.1);
    q[2] = (T)0.05;
    v[0] = v[1] = v[2] = (T)0.0;

    put_str(LABEL);
    put_end();
    CONFIG_TWEAK(cfg);
    st = FN(init)(&ctrl, &cfg, &field);
    NAME(emit_status)("init", st, 0);
    if (st != OMR_OK || field != 0) return 1;
    st = MECANUM((T)0.228, (T)0.158, (T)0.0475, (T)30.0, &wheels, &field);
    NAME(emit_status)("wheels", st, 0);
    if (st != OMR_OK) return 2;

    for (k = 0; k < STEPS; k++) {
        T time = (T)k * dt;
        T sn, cs, s, c, vx, vy, om, ax, ay, aw;
        NAME(sincos)(w * time, &sn, &cs);
        in.q[0] = q[0];
        in.q[1] = q[1];
        in.q[2] = q[2];
        in.v[0] = v[0];
        in.v[1] = v[1];
        in.v[2] = v[2];
        in.q_d[0] = r * cs - r;
        in.q_d[1] = r * sn;
        in.q_d[2] = (T)0.1 * time;
        in.dq_d[0] = -r * w * sn;
        in.dq_d[1] = r * w * cs;
        in.dq_d[2] = (T)0.1;
        in.ddq_d[0] = -r * w * w * cs;
        in.ddq_d[1] = -r * w * w * sn;
        in.ddq_d[2] = (T)0.0;
        f = FN(step_wheels)(&ctrl, &in, dt, &wheels, &out, &al);
        if (f != out.faults || (f & OMR_FAULT_REJECTED) != 0) code |= 4;
        NAME(emit_out)("step", k, &out);
        NAME(emit_alloc)(&al);

        /* Plant: m dv = F - c v, I dw = Mz - c w, body-frame velocity, explicit Euler. */
        vx = v[0];
        vy = v[1];
        om = v[2];
        ax = (al.wrench[0] - friction * vx) / mass + om * vy;
        ay = (al.wrench[1] - friction * vy) / mass - om * vx;
        aw = (al.wrench[2] - friction * om) / inertia;
        NAME(sincos)(q[2], &s, &c);
        q[0] = q[0] + (c * vx - s * vy) * dt;
        q[1] = q[1] + (s * vx + c * vy) * dt;
        q[2] = q[2] + om * dt;
        v[0] = vx + ax * dt;
        v[1] = vy + ay * dt;
        v[2] = om + aw * dt;
    }

    /* A NaN in the measured pose, then dt = 0: refused, zero wrench, nothing changed. */
    NAME(zero_input)(&in);
    in.q[0] = nan_value();
    f = FN(step)(&ctrl, &in, dt, &out);
    if (f != out.faults || (f & (OMR_FAULT_REJECTED | OMR_FAULT_INPUT_NOT_FINITE)) !=
        (OMR_FAULT_REJECTED | OMR_FAULT_INPUT_NOT_FINITE)) code |= 8;
    NAME(emit_out)("nan", 0, &out);
    NAME(zero_input)(&in);
    f = FN(step)(&ctrl, &in, (T)0.0, &out);
    if ((f & (OMR_FAULT_REJECTED | OMR_FAULT_DT_NOT_POSITIVE)) != (OMR_FAULT_REJECTED | OMR_FAULT_DT_NOT_POSITIVE))
        code |= 16;
    NAME(emit_out)("dt0", 0, &out);
    /* A dt above dt_max (0.05 s): clamped, flagged. */
    in.q_d[0] = (T)0.02;
    f = FN(step)(&ctrl, &in, (T)0.2, &out);
    if ((f & OMR_FAULT_DT_ABOVE_MAX) == 0) code |= 16;
    NAME(emit_out)("dtbig", 0, &out);
    /* Null pointers: refused with a status, nothing read or written. */
    f = FN(step)(0, &in, dt, &out);
    NAME(emit_out)("nullctrl", f, &out);
    f = FN(step)(&ctrl, 0, dt, &out);
    NAME(emit_status)("nullin", (omr_status)0, f);
    st = FN(save)(0, state, sizeof state, &n);
    NAME(emit_status)("nullsave", st, 0);

    /* Save, load into a fresh controller, step both identically. */
    st = FN(save)(&ctrl, state, STATE_BYTES - 1, &n);
    NAME(emit_status)("saveshort", st, n);
    st = FN(save)(&ctrl, state, sizeof state, &n);
    NAME(emit_status)("save", st, n);
    if (st != OMR_OK || n != STATE_BYTES) return code | 32;
    put_str("state");
    for (m = 0; m < n; m++) {
        if (m % 64 == 0) {
            put_end();
            put_str("bytes");
        }
        put_byte(state[m]);
    }
    put_end();
    st = FN(init)(&fresh, &cfg, &field);
    if (st != OMR_OK) return code | 1;
    st = FN(load)(&fresh, state, n);
    NAME(emit_status)("load", st, n);
    if (st != OMR_OK) code |= 32;
    NAME(zero_input)(&in);
    in.q_d[0] = (T)0.05;
    in.dq_d[1] = (T)0.1;
    for (k = 0; k < 10; k++) {
        FN(step)(&ctrl, &in, dt, &out);
        FN(step)(&fresh, &in, dt, &out2);
        if (!same_bytes(&out, &out2, sizeof out)) code |= 32;
        NAME(emit_out)("loaded", k, &out2);
    }

    /* One bit flipped: a CRC mismatch, the state kept; then a truncated copy. */
    st = FN(save)(&fresh, state, sizeof state, &n);
    if (st != OMR_OK) code |= 32;
    state[n / 2] ^= 0x10;
    st = FN(load)(&fresh, state, n);
    NAME(emit_status)("corrupt", st, n);
    st = FN(load)(&fresh, state, n - 1);
    NAME(emit_status)("truncated", st, n - 1);
    st = FN(load)(&fresh, 0, n);
    NAME(emit_status)("nullload", st, n);
    FN(step)(&ctrl, &in, dt, &out);
    FN(step)(&fresh, &in, dt, &out2);
    if (!same_bytes(&out, &out2, sizeof out)) code |= 32;
    NAME(emit_out)("kept", 0, &out2);

    /* Reset: the next step is a fresh controller's first. */
    st = FN(reset)(&ctrl);
    NAME(emit_status)("reset", st, 0);
    FN(step)(&ctrl, &in, dt, &out);
    NAME(emit_out)("afterreset", 0, &out);
    return code;
}
