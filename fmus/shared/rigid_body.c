/* The rigid-body quadrotor's geometry and aerodynamics (see rigid_body.h). */
#include <math.h>

#include "cosim.h"
#include "rigid_body.h"

void rb_geometry(const Variables *v, Geometry *geo) {
    const double angle[4] = {v->angle_1, v->angle_2, v->angle_3, v->angle_4};
    const double dir[4] = {v->dir_1, v->dir_2, v->dir_3, v->dir_4};
    int i;
    for (i = 0; i < 4; i++) {
        geo->hub[i][0] = v->arm * cos(angle[i]);
        geo->hub[i][1] = v->arm * sin(angle[i]);
        geo->hub[i][2] = 0.0;
        geo->dir[i] = dir[i];
    }
}

void rb_cross(const double a[3], const double b[3], double c[3]) {
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

void rb_rotation(const double q_in[4], double R[3][3]) {
    double n = sqrt(q_in[0] * q_in[0] + q_in[1] * q_in[1] + q_in[2] * q_in[2] + q_in[3] * q_in[3]);
    double x = q_in[0] / n, y = q_in[1] / n, z = q_in[2] / n, w = q_in[3] / n;
    R[0][0] = 1.0 - 2.0 * (y * y + z * z); R[0][1] = 2.0 * (x * y - z * w); R[0][2] = 2.0 * (x * z + y * w);
    R[1][0] = 2.0 * (x * y + z * w); R[1][1] = 1.0 - 2.0 * (x * x + z * z); R[1][2] = 2.0 * (y * z - x * w);
    R[2][0] = 2.0 * (x * z - y * w); R[2][1] = 2.0 * (y * z + x * w); R[2][2] = 1.0 - 2.0 * (x * x + y * y);
}

void rb_euler(const double q[4], double *phi, double *theta, double *psi) {
    double s = 2.0 * (q[3] * q[1] - q[2] * q[0]);
    *phi = atan2(2.0 * (q[3] * q[0] + q[1] * q[2]), 1.0 - 2.0 * (q[0] * q[0] + q[1] * q[1]));
    *theta = asin(s > 1.0 ? 1.0 : (s < -1.0 ? -1.0 : s));
    *psi = atan2(2.0 * (q[3] * q[2] + q[0] * q[1]), 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]));
}

/* q = qz(psi) (x) qy(theta) (x) qx(phi) */
void rb_quat_zyx(double psi, double theta, double phi, double q[4]) {
    double cz = cos(psi / 2), sz = sin(psi / 2), cy = cos(theta / 2), sy = sin(theta / 2);
    double cx = cos(phi / 2), sx = sin(phi / 2);
    q[0] = cz * cy * sx - sz * sy * cx;
    q[1] = cz * sy * cx + sz * cy * sx;
    q[2] = sz * cy * cx - cz * sy * sx;
    q[3] = cz * cy * cx + sz * sy * sx;
}

void rb_body_wrench(const Variables *v, const Geometry *geo, const double vb[3], const double w[3],
                    const double om[4], double F[3], double M[3]) {
    double speed = sqrt(vb[0] * vb[0] + vb[1] * vb[1] + vb[2] * vb[2]);
    int i, k;
    F[0] = -speed * v->c_Dx * vb[0];  /* parasitic drag at the centre of mass */
    F[1] = -speed * v->c_Dy * vb[1];
    F[2] = -speed * v->c_Dz * vb[2];
    M[0] = M[1] = M[2] = 0.0;
    for (i = 0; i < 4; i++) {
        double wr[3], vi[3], f[3], mr[3];
        rb_cross(w, geo->hub[i], wr);
        for (k = 0; k < 3; k++) vi[k] = vb[k] + wr[k];  /* local airspeed at the hub */
        f[0] = -om[i] * v->k_d * vi[0];                   /* rotor drag (H force) */
        f[1] = -om[i] * v->k_d * vi[1];
        f[2] = v->k_eta * om[i] * om[i] + v->k_h * (vi[0] * vi[0] + vi[1] * vi[1])  /* thrust, translational lift */
               - om[i] * v->k_z * vi[2];                                            /* induced inflow */
        rb_cross(geo->hub[i], f, mr);
        for (k = 0; k < 3; k++) {
            F[k] += f[k];
            M[k] += mr[k];
        }
        M[2] += geo->dir[i] * v->k_m * om[i] * om[i];
    }
}
