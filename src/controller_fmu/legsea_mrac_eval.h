/*
 * legsea_mrac_eval.h: the controller's evaluation (legsea_core.controller.evaluate, Eqs. (33)-(58);
 * the robust modifications of legsea_core.adaptation) written once over a number type, included
 * twice by legsea_mrac_native.c:
 *   - with double: mrac_evaluate, the FMU's outputs (the same operations, in the same order, as the
 *     Python core);
 *   - with double complex: mrac_evaluate_cs, the complex-step twin that gives the exact partial
 *     derivatives of the outputs with respect to the inputs (fmi2GetDirectionalDerivative):
 *     y(u + i eps du) = y(u) + i eps (dy/du) du + O(eps^2), with no subtraction, so eps = 1e-100
 *     gives the derivative to rounding (Squire & Trapp 1998). Every branch is taken on the real
 *     part (MRAC_RE), as the double evaluation takes it, and |x| is the analytic continuation of
 *     the branch taken (MRAC_ABS); at a kink (the dead zone's edges, sign(sigma) = 0, a projection
 *     switching) this is the one-sided derivative of the branch the double evaluation is on.
 * The including file defines MRAC_NUM, MRAC_NAME(x) (the function names), MRAC_RE, MRAC_ABS,
 * MRAC_SIN, MRAC_COS and MRAC_KERNEL (the geometry kernel of legsea_sea_kernel.h for that type).
 * No include guard: it is meant to be included once per number type.
 */
static void MRAC_NAME(gamma_times)(const model_t *m, const MRAC_NUM *x, MRAC_NUM *out) {
    out[0] = m->gx11 * x[0] + m->gx12 * x[1]; out[1] = m->gx21 * x[0] + m->gx22 * x[1]; out[2] = m->gr * x[2];
    out[3] = m->gt11 * x[3] + m->gt12 * x[4]; out[4] = m->gt21 * x[3] + m->gt22 * x[4];
}

/* legsea_core.adaptation._projected_rate: theta'_i after the smooth or box projection of the law y */
static MRAC_NUM MRAC_NAME(projected_rate)(const model_t *m, const double *theta, int i, MRAC_NUM y) {
    if (m->smooth) {
        double c = 0.5 * (m->lo[i] + m->hi[i]), hw = 0.5 * (m->hi[i] - m->lo[i]);
        double f = ((1.0 + m->eps) * (theta[i] - c) * (theta[i] - c) - hw * hw) / (m->eps * hw * hw);
        double fp = 2.0 * (1.0 + m->eps) * (theta[i] - c) / (m->eps * hw * hw);
        return (f > 0.0 && MRAC_RE(y * fp) > 0.0) ? y * (1.0 - f) : y;
    }
    if ((theta[i] >= m->hi[i] && MRAC_RE(y) > 0.0) || (theta[i] <= m->lo[i] && MRAC_RE(y) < 0.0)) return 0.0;
    return y;
}

/* legsea_core.controller.evaluate: y = the 12 outputs, ds = derivatives of xm1..Theta2, *x2dot_out */
static void MRAC_NAME(mrac_evaluate)(const model_t *m, const double *s, const MRAC_NUM *u, double h, MRAC_NUM *y, MRAC_NUM *ds,
                                     MRAC_NUM *x2dot_out) {
    const consts_t *c = &m->c;
    MRAC_NUM r = u[U_R], rd = u[U_RD], rdd = u[U_RDD], x1 = u[U_X1], x2 = u[U_X2], z1 = u[U_Z1], z2 = u[U_Z2];
    if (s[DT] > 0.0) h = s[DT];      /* the differences span the last step */
    int hold = h < m->hmin;          /* a remnant step: hold the last estimate */
    if (m->track) {
        MRAC_NUM r4 = (s[MEM_VALID] > 0.5 && h > 0.0 && !hold) ? (u[U_R3] - s[MEM_R3]) / h : 0.0;
        MRAC_NUM a0 = m->ta0, a1 = m->ta1, b = m->tb, r3 = u[U_R3];
        MRAC_NUM rc = (rdd + a1 * rd + a0 * r) / b, rcd = (r3 + a1 * rdd + a0 * rd) / b, rcdd = (r4 + a1 * r3 + a0 * rdd) / b;
        r = rc; rd = rcd; rdd = rcdd;
    }
    double xm1 = s[XM1], xm2 = s[XM2];
    double kx1 = s[KX1], kx2 = s[KX2], kr = s[KR], t1 = s[TH1], t2 = s[TH2];
    double PB0 = m->PB0, PB1 = m->PB1, Lam = m->Lam;
    MRAC_NUM sx = MRAC_SIN(x1), cx = MRAC_COS(x1);
    double mgd = c->m * c->g * c->d3;
    MRAC_NUM x2dot = (-c->D * x2 - mgd * sx + z1) / c->J;
    if (m->mode != 0 && s[MEM_VALID] > 0.5 && h > 0.0 && hold) {
        if (s[DT] > 0.0) x2dot = s[FILT_PENDING];
    } else if (m->mode != 0 && s[MEM_VALID] > 0.5 && h > 0.0) {
        MRAC_NUM raw = (x2 - s[MEM_X2]) / h;
        if (m->mode == 1) x2dot = raw;
        else { double f = s[FILT_X2DOT]; x2dot = f + h / (m->dtau + h) * (raw - f); }
    }
    MRAC_NUM x2ddot = (-c->D * x2dot - mgd * cx * x2 + z2) / c->J;
    MRAC_NUM xmd1 = m->a11 * xm1 + m->a12 * xm2 + m->b1 * r;
    MRAC_NUM xmd2 = m->a21 * xm1 + m->a22 * xm2 + m->b2 * r;
    MRAC_NUM e1 = x1 - xm1, e2 = x2 - xm2;
    MRAC_NUM sig = PB0 * e1 + PB1 * e2;
    MRAC_NUM sig_d = PB0 * (x2 - xmd1) + PB1 * (x2dot - xmd2);
    MRAC_NUM sa = sig, sa_d = sig_d;
    if (m->robust && m->g0 > 0.0) {
        if (MRAC_RE(sig) > m->g0) { sa = sig - m->g0; sa_d = sig_d; }
        else if (MRAC_RE(sig) < -m->g0) { sa = sig + m->g0; sa_d = sig_d; }
        else { sa = 0.0; sa_d = 0.0; }
    }
    MRAC_NUM d[5], dd[5];
    d[0] = -(m->gx11 * x1 + m->gx12 * x2) * sa;
    d[1] = -(m->gx21 * x1 + m->gx22 * x2) * sa;
    d[2] = -m->gr * r * sa;
    d[3] = -(m->gt11 * sx + m->gt12) * sa;
    d[4] = -(m->gt21 * sx + m->gt22) * sa;
    MRAC_NUM q1 = x2 * sa + x1 * sa_d;
    MRAC_NUM q2 = x2dot * sa + x2 * sa_d;
    MRAC_NUM q4 = cx * x2 * sa + sx * sa_d;
    dd[0] = -(m->gx11 * q1 + m->gx12 * q2);
    dd[1] = -(m->gx21 * q1 + m->gx22 * q2);
    dd[2] = -m->gr * (rd * sa + r * sa_d);
    dd[3] = -(m->gt11 * q4 + m->gt12 * sa_d);
    dd[4] = -(m->gt21 * q4 + m->gt22 * sa_d);
    if (m->robust) {     /* legsea_core.adaptation.modify */
        const double theta[5] = {kx1, kx2, kr, t1, t2};
        if (m->leaks) {
            double dev[5], nn = 0.0;
            MRAC_NUM tmp[5], leak[5];
            for (int i = 0; i < 5; i++) { dev[i] = theta[i] - m->theta0[i]; nn += dev[i] * dev[i]; }
            nn = sqrt(nn);
            double ws = 0.0;     /* legsea_core.adaptation.switching_sigma */
            if (m->sigma_s > 0.0) ws = nn <= m->M0 ? 0.0 : nn <= 2.0 * m->M0 ? m->sigma_s * (nn / m->M0 - 1.0) : m->sigma_s;
            MRAC_NUM w = m->sigma + m->nu * MRAC_ABS(sa) + ws;
            MRAC_NUM w_d = m->nu * sa_d * (MRAC_RE(sa) > 0.0 ? 1.0 : MRAC_RE(sa) < 0.0 ? -1.0 : 0.0);
            for (int i = 0; i < 5; i++) tmp[i] = w * dev[i];
            MRAC_NAME(gamma_times)(m, tmp, leak);
            for (int i = 0; i < 5; i++) d[i] = d[i] - leak[i];
            MRAC_NUM th_d[5];      /* dev' = theta', the rate after the projection (adaptation._projected_rate) */
            for (int i = 0; i < 5; i++) th_d[i] = m->project ? MRAC_NAME(projected_rate)(m, theta, i, d[i]) : d[i];
            if (m->sigma_s > 0.0 && m->M0 < nn && nn <= 2.0 * m->M0) {
                MRAC_NUM acc = 0.0;
                for (int i = 0; i < 5; i++) acc += dev[i] * th_d[i];
                w_d += m->sigma_s / m->M0 * acc / nn;
            }
            for (int i = 0; i < 5; i++) tmp[i] = w_d * dev[i] + w * th_d[i];
            MRAC_NAME(gamma_times)(m, tmp, leak);
            for (int i = 0; i < 5; i++) dd[i] = dd[i] - leak[i];
        }
        if (m->smooth)       /* legsea_core.adaptation.smooth_projection */
            for (int i = 0; i < 5; i++) {
                double c = 0.5 * (m->lo[i] + m->hi[i]), hw = 0.5 * (m->hi[i] - m->lo[i]);
                double f = ((1.0 + m->eps) * (theta[i] - c) * (theta[i] - c) - hw * hw) / (m->eps * hw * hw);
                double fp = 2.0 * (1.0 + m->eps) * (theta[i] - c) / (m->eps * hw * hw);
                if (f > 0.0 && MRAC_RE(d[i] * fp) > 0.0) {
                    MRAC_NUM y = d[i];
                    d[i] = y * (1.0 - f);
                    dd[i] = dd[i] * (1.0 - f) - y * fp * d[i];
                }
            }
        else if (m->project)
            for (int i = 0; i < 5; i++)
                if ((theta[i] >= m->hi[i] && MRAC_RE(d[i]) > 0.0) || (theta[i] <= m->lo[i] && MRAC_RE(d[i]) < 0.0)) { d[i] = 0.0; dd[i] = 0.0; }
    }
    if (m->ascale != 1.0)       /* 0: non-adaptive back-stepping (fixed gains) */
        for (int i = 0; i < 5; i++) { d[i] = m->ascale * d[i]; dd[i] = m->ascale * dd[i]; }
    MRAC_NUM kx1_d = d[0], kx2_d = d[1], kr_d = d[2], t1_d = d[3], t2_d = d[4];
    MRAC_NUM kx1_dd = dd[0], kx2_dd = dd[1], kr_dd = dd[2], t1_dd = dd[3], t2_dd = dd[4];
    MRAC_NUM p4d = cx * x2;
    MRAC_NUM p4dd = -sx * x2 * x2 + cx * x2dot;
    MRAC_NUM v_x = kx1 * x1 + kx2 * x2 + kr * r + t1 * sx + t2;
    MRAC_NUM v_x_d = (kx1_d * x1 + kx2_d * x2 + kr_d * r + t1_d * sx + t2_d
                    + kx1 * x2 + kx2 * x2dot + kr * rd + t1 * p4d);
    MRAC_NUM v_x_dd = (kx1_dd * x1 + kx2_dd * x2 + kr_dd * r + t1_dd * sx + t2_dd
                     + 2.0 * (kx1_d * x2 + kx2_d * x2dot + kr_d * rd + t1_d * p4d)
                     + kx1 * x2dot + kx2 * x2ddot + kr * rdd + t1 * p4dd);
    MRAC_NUM v_1 = v_x_d - 2.0 * sig * Lam - m->k1 * (z1 - v_x);
    MRAC_NUM v_1_d = v_x_dd - 2.0 * sig_d * Lam - m->k1 * (z2 - v_x_d);
    MRAC_NUM k[8];
    MRAC_KERNEL(c, x1, 2, k);
    MRAC_NUM L = k[0], sd = k[3], G0 = k[5], G1 = k[6], G2 = k[7];
    MRAC_NUM grav = (c->m / c->m_C) * c->g * c->d3 * sx * L / (c->d6 * c->d7 * sd);
    MRAC_NUM Gd = G1 * x2;
    MRAC_NUM Gdd = G2 * x2 * x2 + G1 * x2dot;
    MRAC_NUM f2;
    if (m->eq30)
        f2 = (-z2 * (2.0 * Gd + c->zeta * G0) - z1 * (Gdd + c->omega2 * G0 + c->zeta * Gd) - grav) / G0;
    else
        f2 = (-2.0 * z2 * Gd - z1 * (Gdd + c->omega2 * G0) - grav) / G0;
    MRAC_NUM U = G0 * (-f2 + v_1_d - m->k2 * (z2 - v_1) - (z1 - v_x));
    y[0] = U; y[1] = v_x; y[2] = v_1; y[3] = xm1; y[4] = xm2; y[5] = e1; y[6] = e2;
    y[7] = kx1; y[8] = kx2; y[9] = kr; y[10] = t1; y[11] = t2;
    ds[0] = xmd1; ds[1] = xmd2; ds[2] = kx1_d; ds[3] = kx2_d; ds[4] = kr_d; ds[5] = t1_d; ds[6] = t2_d;
    *x2dot_out = x2dot;
}

