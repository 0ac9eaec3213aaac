#ifndef MODEL_H
#define MODEL_H

#include "model_vars.h"
#include "rigid_body.h"

/* state: position, world velocity, quaternion (x y z w, body to world), body rates, rotor speeds */
enum { S_P = 0, S_V = 3, S_Q = 6, S_W = 10, S_OM = 13, N_STATES = 17 };

typedef struct {
    Variables v;
    double s[N_STATES];
    double psi;          /* yaw, unwrapped along the internal steps */
    Geometry geo;        /* hubs and spin directions, from arm, angle_i, dir_i */
} ModelData;

#endif
