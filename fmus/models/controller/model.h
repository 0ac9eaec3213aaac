#ifndef MODEL_H
#define MODEL_H

#include "model_vars.h"

#include "heading.h"

/* What the discrete law carries from one sample to the next. */
typedef struct LawState {
    double w_hat[2];  /* wind estimate, to be used at the next sample (mid-step: W_hat at the last sample) */
    double S_prev[2]; /* mid-step discretisation: S at the last sample */
    HeadingState hd;  /* heading loop (fmus/shared/heading.c) */
} LawState;

HEADING_MODEL_DATA

#endif
