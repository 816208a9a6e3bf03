/* df_fmu.h - the co-simulation core of a Dualflow FMU (docs/fmu.md).
 *
 * One instance holds everything of one running controller: the program's state
 * (df_storage, program.h), its runtime record (df_prog), the HAL the program reads and
 * writes (here: the FMU's input and output variables) and the tick. Nothing is global:
 * two instances in one process are independent. Nothing is allocated after the
 * instance: a step only runs ticks of the generated program.
 *
 * The FMI 2 and FMI 3 wrappers (df_fmi2.c, df_fmi3.c) call only this interface; the
 * variables (df_fmu_model.c, generated) say which value reference is which input,
 * output or parameter.
 */
#ifndef DF_FMU_H
#define DF_FMU_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "df_fmu_model.h"
#include "dualflow_rt.h"
#include "program.h"

/* the HAL of the FMU: the inputs the program reads, the commands it writes */
struct df_hal {
    double pos[DFM_NCHANNELS];
    int pos_status[DFM_NCHANNELS];
    int act_status[DFM_NCHANNELS];
    bool left[DFM_NCHANNELS], right[DFM_NCHANNELS];
    double u[DFM_NCHANNELS];
};

/* variable types */
#define DFM_T_REAL 0
#define DFM_T_INT 1
#define DFM_T_BOOL 2
#define DFM_T_STRING 3

/* what a variable is */
#define DFM_POS 0          /* input: a position sensor's reading (channel) */
#define DFM_POS_STATUS 1   /* input: its status */
#define DFM_ACT_STATUS 2   /* input: an actuator's status */
#define DFM_TOUCH_LEFT 3   /* input: a touch sensor (channel) */
#define DFM_TOUCH_RIGHT 4
#define DFM_COMMAND 5      /* output: an actuator's command (channel) */
#define DFM_EVENT 6        /* output: 0 running, 1 done, 2 error */
#define DFM_ERROR 7        /* output: 0, or 1 + the error site */
#define DFM_ERROR_CODE 8   /* output: the error's code */
#define DFM_ERROR_ELEMENT 9 /* output: the diagram element that raised it */
#define DFM_TICKS 10       /* output: ticks run */
#define DFM_PARAM 11       /* parameter: an attribute; channel: its index in the state's r
                            * (Real) or i (Integer), settable before initialisation; or
                            * -1: folded into the code (only its start is accepted) */

typedef struct {
    const char *name;
    int type, role, channel;
    double start;
} dfm_var;

extern const dfm_var DFM_VARS[];
extern const unsigned DFM_NVARS;

#define DFM_MSG 512

typedef struct {
    df_storage st;
    df_prog P;
    df_hal hal;
    int64_t k;     /* the next tick */
    int started;   /* the initial commands are out (initialisation ended) */
    int warned;    /* the program's error was reported */
    char msg[DFM_MSG];
} df_fmu;

/* as just instantiated: the program bound, initialised and started, the inputs at
 * their start values */
void df_fmu_reset(df_fmu *F);
/* the end of initialisation: the initial commands; 0, or -1 (message in F->msg) */
int df_fmu_start(df_fmu *F);
/* h seconds (a whole number of ticks) with the inputs held: 0 ok, 1 the program's
 * error became visible in this step (F->msg names its element; the safe state is on),
 * -1 the step cannot be done (F->msg) */
int df_fmu_step(df_fmu *F, double h);
int df_fmu_finished(const df_fmu *F);

/* 0, or -1 (F->msg): no such variable of that type, or a value it cannot take */
int df_fmu_get_real(df_fmu *F, unsigned vr, double *v);
int df_fmu_get_int(df_fmu *F, unsigned vr, int32_t *v);
int df_fmu_get_bool(df_fmu *F, unsigned vr, bool *v);
int df_fmu_get_string(df_fmu *F, unsigned vr, const char **v);
int df_fmu_set_real(df_fmu *F, unsigned vr, double v);
int df_fmu_set_int(df_fmu *F, unsigned vr, int32_t v);
int df_fmu_set_bool(df_fmu *F, unsigned vr, bool v);

#endif
