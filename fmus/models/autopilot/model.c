/* Autopilot, docs/vehicle.md section 2: the cascade that makes the rigid body an
 * R-plane vehicle. At each sample (start_time + k h_a, outputs held between):
 *   altitude   a_z = k_pz (z_d - z) - k_dz vz
 *   airspeed   e_f = (cos psi, sin psi, 0), e_l = (-sin psi, cos psi, 0), va the air-relative velocity:
 *              a_f = k_v (sat(v_q, v_max) - va.e_f), a_l = -k_v va.e_l + r va.e_f (no side-slip; the
 *              second term is the turn's centripetal part)
 *   force      F_d = m (a_f e_f + a_l e_l + (a_z + g) e_z) - R A_b, A_b the aerodynamic body force the
 *              plant model predicts at the current state (everything but k_eta Om^2: parasitic and rotor
 *              drag, induced inflow, translational lift), when feedforward is on
 *   tilt       at most tilt_max from vertical, the vertical part kept (and kept positive)
 *   thrust     T = F_d . (R e_z); desired attitude: body z along F_d, the yaw psi kept
 *   attitude   M = I (-kp_att e_R - kd_att w) + w x (I w), e_R = 1/2 vee(R_d^T R - R^T R_d); M_z = tau_psi
 *   mixer      f = mix^-1 [T, M_x, M_y, M_z]; when a rotor would leave [0, f_max] the yaw moment is cut
 *              (as little as possible), then the forces clipped; Om_c = sqrt(f / k_eta).
 * saturated = tilt limit or a rotor out of [0, f_max] before the cut. */
#include <math.h>

#include "cosim.h"
#include "rigid_body.h"

static double sat(double u, double limit) { return fmax(-limit, fmin(limit, u)); }

/* Gauss-Jordan with partial pivoting; the mixer of any sane geometry is regular. */
static bool invert4(double a[4][4], double inv[4][4]) {
    int i, j, k;
    for (i = 0; i < 4; i++)
        for (j = 0; j < 4; j++) inv[i][j] = i == j ? 1.0 : 0.0;
    for (i = 0; i < 4; i++) {
        int p = i;
        for (k = i + 1; k < 4; k++)
            if (fabs(a[k][i]) > fabs(a[p][i])) p = k;
        if (fabs(a[p][i]) < 1e-300) return false;
        for (j = 0; j < 4; j++) {
            double t = a[i][j]; a[i][j] = a[p][j]; a[p][j] = t;
            t = inv[i][j]; inv[i][j] = inv[p][j]; inv[p][j] = t;
        }
        for (k = 0; k < 4; k++) {
            double f;
            if (k == i) continue;
            f = a[k][i] / a[i][i];
            for (j = 0; j < 4; j++) {
                a[k][j] -= f * a[i][j];
                inv[k][j] -= f * inv[i][j];
            }
        }
    }
    for (i = 0; i < 4; i++)
        for (j = 0; j < 4; j++) inv[i][j] /= a[i][i];
    return true;
}

static void sample(ModelData *m) {
    Variables *v = &m->v;
    const double q[4] = {v->qx, v->qy, v->qz, v->qw}, w[3] = {v->p_b, v->q_b, v->r_b};
    const double va[3] = {v->va_x, v->va_y, v->va_z}, om[4] = {v->omega_1, v->omega_2, v->omega_3, v->omega_4};
    const double I[3] = {v->Ixx, v->Iyy, v->Izz}, f_max = v->k_eta * v->omega_max * v->omega_max;
    double R[3][3], phi, theta, psi, ef[3], el[3], vf, vl, a_f, a_l, a_z, F[3], horiz, limit, b3[3], c1[3], b2[3];
    double b1[3], Rd[3][3], E[3][3], eR[3], Iw[3], gyro[3], M[3], TM[4], f0[4], col[4], s_hi = 1.0;
    double n, T, tilt_limited = 0.0, rotor_limited = 0.0;
    int i, j, k;

    rb_rotation(q, R);
    rb_euler(q, &phi, &theta, &psi);
    ef[0] = cos(psi); ef[1] = sin(psi); ef[2] = 0.0;
    el[0] = -sin(psi); el[1] = cos(psi); el[2] = 0.0;
    vf = va[0] * ef[0] + va[1] * ef[1];
    vl = va[0] * el[0] + va[1] * el[1];
    a_z = v->k_pz * (v->z_d - v->z) - v->k_dz * v->vz;
    a_f = v->k_v * (sat(v->v_q, v->v_max) - vf);
    a_l = -v->k_v * vl + v->r * vf;
    for (i = 0; i < 3; i++) F[i] = v->m * (a_f * ef[i] + a_l * el[i] + (i == 2 ? a_z + v->g : 0.0));
    if (v->feedforward) {  /* the plant model's aerodynamic force at this state, in the world frame */
        double vb[3], Fb[3], Mb[3];
        for (i = 0; i < 3; i++) vb[i] = R[0][i] * va[0] + R[1][i] * va[1] + R[2][i] * va[2];
        rb_body_wrench(v, &m->geo, vb, w, om, Fb, Mb);
        for (i = 0; i < 4; i++) Fb[2] -= v->k_eta * om[i] * om[i];  /* the rotor thrust is what we command */
        for (i = 0; i < 3; i++) F[i] -= R[i][0] * Fb[0] + R[i][1] * Fb[1] + R[i][2] * Fb[2];
    }
    /* tilt limit: keep the vertical part (at least a tenth of the weight), shorten the horizontal one */
    if (F[2] < 0.1 * v->m * v->g) {
        F[2] = 0.1 * v->m * v->g;
        tilt_limited = 1.0;
    }
    horiz = hypot(F[0], F[1]);
    limit = F[2] * tan(v->tilt_max);
    if (horiz > limit) {
        F[0] *= limit / horiz;
        F[1] *= limit / horiz;
        tilt_limited = 1.0;
    }
    n = sqrt(F[0] * F[0] + F[1] * F[1] + F[2] * F[2]);
    for (i = 0; i < 3; i++) b3[i] = F[i] / n;
    T = F[0] * R[0][2] + F[1] * R[1][2] + F[2] * R[2][2];
    v->tilt_d = acos(fmin(1.0, b3[2]));
    v->thrust_d = T;

    /* desired attitude: b3 along F, the heading psi kept (RotorPy's SE(3) construction) */
    c1[0] = ef[0]; c1[1] = ef[1]; c1[2] = 0.0;
    rb_cross(b3, c1, b2);
    n = sqrt(b2[0] * b2[0] + b2[1] * b2[1] + b2[2] * b2[2]);
    for (i = 0; i < 3; i++) b2[i] /= n;
    rb_cross(b2, b3, b1);
    for (i = 0; i < 3; i++) {
        Rd[i][0] = b1[i];
        Rd[i][1] = b2[i];
        Rd[i][2] = b3[i];
    }
    for (i = 0; i < 3; i++)  /* E = 1/2 (Rd^T R - R^T Rd) */
        for (j = 0; j < 3; j++) {
            double a = 0.0, b = 0.0;
            for (k = 0; k < 3; k++) {
                a += Rd[k][i] * R[k][j];
                b += R[k][i] * Rd[k][j];
            }
            E[i][j] = 0.5 * (a - b);
        }
    eR[0] = E[2][1];
    eR[1] = E[0][2];
    eR[2] = E[1][0];
    for (i = 0; i < 3; i++) Iw[i] = I[i] * w[i];
    rb_cross(w, Iw, gyro);
    for (i = 0; i < 3; i++) M[i] = I[i] * (-v->kp_att * eR[i] - v->kd_att * w[i]) + gyro[i];
    M[2] = v->tau_psi;  /* the paper's heading loop acts on the real yaw axis */

    /* mixer; f = f0 + s M_z col with s in [0, 1] the part of the yaw moment kept */
    TM[0] = T; TM[1] = M[0]; TM[2] = M[1]; TM[3] = 0.0;
    for (i = 0; i < 4; i++) {
        f0[i] = 0.0;
        for (j = 0; j < 3; j++) f0[i] += m->mix_inv[i][j] * TM[j];
        col[i] = m->mix_inv[i][3] * M[2];
        if (f0[i] + col[i] < 0.0 || f0[i] + col[i] > f_max) rotor_limited = 1.0;
    }
    for (i = 0; i < 4; i++) {  /* the largest s with 0 <= f0 + s col <= f_max for every rotor */
        if (col[i] > 0.0) s_hi = fmin(s_hi, (f_max - f0[i]) / col[i]);
        else if (col[i] < 0.0) s_hi = fmin(s_hi, -f0[i] / col[i]);
    }
    s_hi = fmax(0.0, s_hi);
    v->yaw_moment = s_hi * M[2];
    {
        double *out[4] = {&v->omega_c_1, &v->omega_c_2, &v->omega_c_3, &v->omega_c_4};
        for (i = 0; i < 4; i++) {
            double f = fmin(f_max, fmax(0.0, f0[i] + s_hi * col[i]));
            *out[i] = sqrt(f / v->k_eta);
        }
    }
    v->tilt_limited = tilt_limited;
    v->rotor_limited = rotor_limited;
    v->saturated = (tilt_limited > 0.0 || rotor_limited > 0.0) ? 1.0 : 0.0;
}

/* May run several times in initialization mode: rebuilt from the parameters;
 * the initial outputs are those of sample 0 from the current inputs. */
Status model_initialize(Instance *inst, ModelData *m) {
    double mix[4][4];
    int i;
    rb_geometry(&m->v, &m->geo);
    for (i = 0; i < 4; i++) {  /* [T, M_x, M_y, M_z] = mix f: hub y f, -hub x f, dir k_m/k_eta f */
        mix[0][i] = 1.0;
        mix[1][i] = m->geo.hub[i][1];
        mix[2][i] = -m->geo.hub[i][0];
        mix[3][i] = m->geo.dir[i] * m->v.k_m / m->v.k_eta;
    }
    if (!invert4(mix, m->mix_inv)) {
        cosim_error(inst, "autopilot: the mixer of this rotor geometry (arm, angle_i, dir_i, k_m) is singular");
        return STATUS_ERROR;
    }
    m->k = 0;
    sample(m);
    return STATUS_OK;
}

/* every sample t_k = start + k h_a before t + h, with the inputs held over the step */
Status model_do_step(Instance *inst, ModelData *m, double t, double h) {
    const int64_t n = (int64_t)ceil(cosim_grid(inst, t + h, inst->start_time, m->v.h_a));
    for (; m->k < n; m->k++) sample(m);
    return STATUS_OK;
}

void model_calculate_outputs(const Instance *inst, ModelData *m, double t) {
    (void)inst;
    (void)m;
    (void)t;
}
