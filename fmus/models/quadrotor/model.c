/* Rigid-body quadrotor, docs/vehicle.md section 1: the equations and nothing else.
 * The model is that of RotorPy's Multirotor (aero on, no ground): thrust
 * k_eta Om^2 plus translational lift k_h (v_x^2 + v_y^2) at each hub, rotor drag
 * -Om diag(k_d, k_d, k_z) v_i at each hub (its z part is the induced inflow),
 * parasitic drag -|v_b| diag(c_D) v_b at the centre of mass, reaction torques
 * dir_i k_m Om_i^2, first-order motors; inputs held over a communication step. */
#include <math.h>

#include "cosim.h"
#include "rigid_body.h"
#include "rk4.h"

typedef char state_fits_rk4[N_STATES <= RK4_MAX_STATES ? 1 : -1];  /* rk4.h's stage arrays */

static const double PI = 3.14159265358979323846;

static double clip(double u, double lo, double hi) { return fmax(lo, fmin(hi, u)); }
static double wrap(double a) { return a - 2.0 * PI * ceil((a - PI) / (2.0 * PI)); }

static void derivatives(const void *model, const double *s, double *d) {
    const ModelData *m = (const ModelData *)model;
    const Variables *v = &m->v;
    const double wind[3] = {v->wind_x, v->wind_y, v->wind_z};
    const double cmd[4] = {v->omega_c_1, v->omega_c_2, v->omega_c_3, v->omega_c_4};
    const double *q = s + S_Q, *w = s + S_W;
    const double I[3] = {v->Ixx, v->Iyy, v->Izz};
    double R[3][3], vb[3], F[3], M[3], Iw[3], gyro[3];
    int i, k;
    rb_rotation(q, R);
    for (i = 0; i < 3; i++) {  /* vb = R^T (v - W) */
        vb[i] = 0.0;
        for (k = 0; k < 3; k++) vb[i] += R[k][i] * (s[S_V + k] - wind[k]);
    }
    rb_body_wrench(v, &m->geo, vb, w, s + S_OM, F, M);
    for (i = 0; i < 3; i++) {
        d[S_P + i] = s[S_V + i];
        d[S_V + i] = (R[i][0] * F[0] + R[i][1] * F[1] + R[i][2] * F[2]) / v->m;
        Iw[i] = I[i] * w[i];
    }
    d[S_V + 2] -= v->g;
    rb_cross(w, Iw, gyro);
    for (i = 0; i < 3; i++) d[S_W + i] = (M[i] - gyro[i]) / I[i];
    /* q' = 1/2 q (x) (w, 0) */
    d[S_Q + 0] = 0.5 * (q[3] * w[0] + q[1] * w[2] - q[2] * w[1]);
    d[S_Q + 1] = 0.5 * (q[3] * w[1] + q[2] * w[0] - q[0] * w[2]);
    d[S_Q + 2] = 0.5 * (q[3] * w[2] + q[0] * w[1] - q[1] * w[0]);
    d[S_Q + 3] = -0.5 * (q[0] * w[0] + q[1] * w[1] + q[2] * w[2]);
    for (i = 0; i < 4; i++) d[S_OM + i] = (clip(cmd[i], v->omega_min, v->omega_max) - s[S_OM + i]) / v->tau_m;
}

static void normalise(double q[4]) {
    double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    int i;
    for (i = 0; i < 4; i++) q[i] /= n;
}

static double yaw_of(const double q[4]) {
    double phi, theta, psi;
    rb_euler(q, &phi, &theta, &psi);
    return psi;
}

/* Trim: the level hover, or, for a non-zero initial velocity (or trim = true),
 * the attitude with yaw psi0 and the common rotor speed at which the vehicle
 * does not accelerate at air velocity v(0) - W(0). With w = 0 and equal rotor
 * speeds all hubs see the same airspeed, so every moment cancels (the rotors
 * are symmetric about the centre of mass, the reaction torques sum to zero)
 * and only the force balance R F_b = m g e_z is left: fixed-point iteration on
 * the thrust direction b3 = (m g e_z - R N_b) / |.|, with N_b the non-thrust
 * body force (drags, inflow), and 4 (k_eta Om^2 + k_h v_xy^2) = |.|. */
static Status trim(Instance *inst, ModelData *m) {
    const Variables *v = &m->v;
    const double va[3] = {m->s[S_V + 0] - v->wind_x, m->s[S_V + 1] - v->wind_y, m->s[S_V + 2] - v->wind_z};
    const double zero[3] = {0.0, 0.0, 0.0};
    double q[4], R[3][3], om = sqrt(v->m * v->g / (4.0 * v->k_eta)), phi = 0.0, theta = 0.0;
    int it, i, k;
    for (it = 0; it < 200; it++) {
        double vb[3], F[3], Mb[3], oms[4] = {om, om, om, om}, N[3], Fw[3], c[3], norm, lift, om_new;
        double phi_new, theta_new;
        rb_quat_zyx(v->psi0, theta, phi, q);
        rb_rotation(q, R);
        for (i = 0; i < 3; i++) {
            vb[i] = 0.0;
            for (k = 0; k < 3; k++) vb[i] += R[k][i] * va[k];
        }
        rb_body_wrench(v, &m->geo, vb, zero, oms, F, Mb);
        lift = 4.0 * (v->k_eta * om * om + v->k_h * (vb[0] * vb[0] + vb[1] * vb[1]));
        N[0] = F[0];
        N[1] = F[1];
        N[2] = F[2] - lift;
        for (i = 0; i < 3; i++) Fw[i] = (i == 2 ? v->m * v->g : 0.0) - (R[i][0] * N[0] + R[i][1] * N[1] + R[i][2] * N[2]);
        norm = sqrt(Fw[0] * Fw[0] + Fw[1] * Fw[1] + Fw[2] * Fw[2]);
        c[0] = (cos(v->psi0) * Fw[0] + sin(v->psi0) * Fw[1]) / norm;  /* Rz(-psi0) b3 */
        c[1] = (-sin(v->psi0) * Fw[0] + cos(v->psi0) * Fw[1]) / norm;
        c[2] = Fw[2] / norm;
        phi_new = asin(clip(-c[1], -1.0, 1.0));
        theta_new = atan2(c[0], c[2]);
        om_new = (norm / 4.0 - v->k_h * (vb[0] * vb[0] + vb[1] * vb[1])) / v->k_eta;
        if (!(om_new > 0.0)) break;
        om_new = sqrt(om_new);
        if (fabs(om_new - om) < 1e-12 * om && fabs(phi_new - phi) < 1e-15 && fabs(theta_new - theta) < 1e-15) {
            om = om_new; phi = phi_new; theta = theta_new;
            rb_quat_zyx(v->psi0, theta, phi, q);
            if (om < v->omega_min || om > v->omega_max) break;
            for (i = 0; i < 4; i++) m->s[S_Q + i] = q[i];
            for (i = 0; i < 4; i++) m->s[S_OM + i] = om;
            return STATUS_OK;
        }
        om = om_new; phi = phi_new; theta = theta_new;
    }
    cosim_error(inst, "quadrotor: no trim for the initial air velocity (%g, %g, %g) m/s within the rotor limits "
                "[%g, %g] rad/s (last rotor speed %g rad/s, roll %g rad, pitch %g rad)",
                va[0], va[1], va[2], v->omega_min, v->omega_max, om, phi, theta);
    return STATUS_ERROR;
}

Status model_initialize(Instance *inst, ModelData *m) {
    const Variables *v = &m->v;
    int i;
    rb_geometry(v, &m->geo);
    m->s[S_P + 0] = v->x0;
    m->s[S_P + 1] = v->y0;
    m->s[S_P + 2] = v->z0;
    m->s[S_V + 0] = v->vx0;
    m->s[S_V + 1] = v->vy0;
    m->s[S_V + 2] = v->vz0;
    if (v->v_a0 != 0.0) {  /* airspeed along the heading: flying with the air mass */
        m->s[S_V + 0] += v->v_a0 * cos(v->psi0) + v->wind_x;
        m->s[S_V + 1] += v->v_a0 * sin(v->psi0) + v->wind_y;
        m->s[S_V + 2] += v->wind_z;
    }
    for (i = 0; i < 3; i++) m->s[S_W + i] = 0.0;
    m->psi = v->psi0;
    if (v->trim || m->s[S_V + 0] != 0.0 || m->s[S_V + 1] != 0.0 || m->s[S_V + 2] != 0.0) return trim(inst, m);
    rb_quat_zyx(v->psi0, 0.0, 0.0, m->s + S_Q);  /* level hover at rest */
    for (i = 0; i < 4; i++) m->s[S_OM + i] = sqrt(v->m * v->g / (4.0 * v->k_eta));
    return STATUS_OK;
}

void model_calculate_outputs(const Instance *inst, ModelData *m, double t) {
    Variables *v = &m->v;
    const double *s = m->s, *q = s + S_Q;
    double sp, cp, yaw;
    (void)inst;
    (void)t;
    v->x = s[S_P + 0];
    v->y = s[S_P + 1];
    v->z = s[S_P + 2];
    v->vx = s[S_V + 0];
    v->vy = s[S_V + 1];
    v->vz = s[S_V + 2];
    v->qx = q[0];
    v->qy = q[1];
    v->qz = q[2];
    v->qw = q[3];
    rb_euler(q, &v->phi, &v->theta, &yaw);
    v->psi = m->psi;  /* the unwrapped yaw */
    v->p_b = s[S_W + 0];
    v->q_b = s[S_W + 1];
    v->r_b = s[S_W + 2];
    v->r = (v->q_b * sin(v->phi) + v->r_b * cos(v->phi)) / cos(v->theta);
    v->omega_1 = s[S_OM + 0];
    v->omega_2 = s[S_OM + 1];
    v->omega_3 = s[S_OM + 2];
    v->omega_4 = s[S_OM + 3];
    v->va_x = v->vx - v->wind_x;
    v->va_y = v->vy - v->wind_y;
    v->va_z = v->vz - v->wind_z;
    sp = sin(v->psi);
    cp = cos(v->psi);
    v->v_a = v->va_x * cp + v->va_y * sp;
}

Status model_do_step(Instance *inst, ModelData *m, double t, double h) {
    /* n sub-steps of h_int, the last one shortened to land exactly on t + h;
     * the quaternion renormalised and the yaw unwrapped after each */
    long n = rk4_substeps(h, m->v.h_int), i;
    (void)inst;
    (void)t;
    for (i = 0; i < n; i++) {
        rk4_step(derivatives, m, m->s, N_STATES, rk4_substep(i, n, h, m->v.h_int));
        normalise(m->s + S_Q);
        m->psi += wrap(yaw_of(m->s + S_Q) - m->psi);
    }
    return STATUS_OK;
}
