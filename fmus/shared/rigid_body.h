/* The rigid-body quadrotor's geometry and aerodynamics (docs/vehicle.md section 1),
 * shared by the plant (models/quadrotor) and the autopilot's aerodynamic
 * feed-forward (models/autopilot), so that the autopilot predicts exactly the
 * force the plant applies. A model lists it in model.toml ([model] uses =
 * ["rigid_body"]) and must declare the vehicle parameters m, arm, angle_1..4,
 * dir_1..4, c_Dx, c_Dy, c_Dz, k_eta, k_m, k_d, k_z, k_h. */
#ifndef RIGID_BODY_H
#define RIGID_BODY_H

#include "model_vars.h"

typedef struct {
    double hub[4][3];  /* rotor hub positions in the body frame */
    double dir[4];     /* spin directions: sign of each reaction torque about body z */
} Geometry;

void rb_geometry(const Variables *v, Geometry *geo);
void rb_cross(const double a[3], const double b[3], double c[3]);
/* body to world rotation of q = (x, y, z, w), normalised first */
void rb_rotation(const double q[4], double R[3][3]);
/* ZYX Euler angles of a unit quaternion, and the quaternion of given angles */
void rb_euler(const double q[4], double *phi, double *theta, double *psi);
void rb_quat_zyx(double psi, double theta, double phi, double q[4]);
/* The body-frame force and moment at body airspeed vb, body rates w and rotor
 * speeds om: thrust k_eta om^2 plus translational lift, rotor drag with its
 * induced-inflow z part, parasitic drag, reaction torques. */
void rb_body_wrench(const Variables *v, const Geometry *geo, const double vb[3], const double w[3],
                    const double om[4], double F[3], double M[3]);

#endif
