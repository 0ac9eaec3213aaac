#ifndef MODEL_H
#define MODEL_H

#include <stdint.h>

#include "model_vars.h"
#include "rigid_body.h"

typedef struct {
    Variables v;
    Geometry geo;
    double mix_inv[4][4];  /* rotor forces from [T, M_x, M_y, M_z] */
    int64_t k;             /* index of the next sample, taken at start_time + k h_a */
} ModelData;

#endif
