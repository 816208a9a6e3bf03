/* df_plant.h - the simulated X-Y table with gripper in C99: the same machine as the
 * Python reference engine machine/_machine.py, operation for operation (same state, same
 * order of floating-point operations), so that both give the same numbers.
 *
 * What needs scipy (the matrix exponentials of the axis models) or Python's rounding
 * rules (tick of each fault, trip time) is computed in Python by the reference
 * (machine/_plant.py) and passed in through a parameter file (dfp_load): both
 * engines then use the very same constants.
 *
 * One tick, as a generated program drives it (docs/language.md, section 9.3):
 *     dfp_read_position / dfp_read_touch / dfp_*_status   sensors at t_k
 *     ... the program reacts and commits ...
 *     dfp_write_actuator                                  held until rewritten
 *     dfp_channels                                        trace row for t_k
 *     dfp_step                                            t_k -> t_k+1
 *
 * No heap, no recursion: the whole machine is one fixed-size struct.
 */
#ifndef DF_PLANT_H
#define DF_PLANT_H

#include <stdbool.h>
#include <stdint.h>

/* DFP_AXES, the statuses DFP_OK ... DFP_END_STOP, the fault kinds DFP_F_*,
 * DFP_MAX_FAULTS, DFP_NCHANNELS and DFP_CHANNEL_NAMES: generated from the one list of
 * machine/_kinds.py, which the Python engine uses too (machine.c_files() writes it). */
#include "df_plant_kinds.h"

#define DFP_MAX_MASSES (DFP_MAX_FAULTS + 1)

/* errors of the plant interface (the Python engine raises ValueError) */
#define DFP_ERR_NAN_COMMAND (-10)
#define DFP_ERR_TOUCH_CHANNEL (-11)
#define DFP_ERR_CHANNEL (-12)

#define DFP_NEVER ((int64_t)1 << 62)

/* The exact zero-order-hold discretisation of one axis over a tick:
 * x' = a11 x + a12 v + g1 F,  v' = a21 x + a22 v + g2 F. */
typedef struct {
    double a11, a12, a21, a22, g1, g2;
} dfp_mat;

typedef struct {
    int64_t tick; /* first tick at or after its time (Python's ceil(at/tick - 1e-9)) */
    int kind;
    int channel;  /* -1: none */
    int has_value;
    double value;
} dfp_fault;

typedef struct {
    double tick;
    int64_t ticks; /* the scenario's run length */
    /* axes, in channel order x, y, fingers */
    double initial[DFP_AXES], stop_low[DFP_AXES], stop_high[DFP_AXES];
    double mass[DFP_AXES], gain[DFP_AXES], u_max[DFP_AXES];
    int stop_fault[DFP_AXES];
    dfp_mat free_mats[DFP_AXES];
    /* sensors */
    double cpm, noise, stuck_threshold; /* cpm: sensor counts per metre, 0: none */
    uint64_t seed;
    int touch_channel;
    int64_t trip_ticks;
    double gravity, finger_thickness, finger_depth, pad;
    /* the object */
    int present;
    double ox, oy, width, depth, omass, mu, grip_mu;
    /* matrices of the x and y axes carrying a gripped object of each possible mass */
    int n_masses;
    double grip_mass[DFP_MAX_MASSES];
    dfp_mat grip_mats[DFP_MAX_MASSES][2];
    /* faults, in time order */
    int n_faults;
    dfp_fault faults[DFP_MAX_FAULTS];
} dfp_params;

typedef struct {
    dfp_params prm;
    double tick;
    int64_t k;
    double x[DFP_AXES], v[DFP_AXES], u[DFP_AXES], f[DFP_AXES], ext[DFP_AXES];
    double lo[DFP_AXES], hi[DFP_AXES], mass[DFP_AXES], gain[DFP_AXES], egain[DFP_AXES];
    double umax[DFP_AXES];
    int stop_fault[DFP_AXES], stop[DFP_AXES];
    dfp_mat free_m[DFP_AXES], mats[DFP_AXES];
    bool general;
    double cpm, noise;
    uint64_t seed;
    int touch_ch;
    int smode[DFP_AXES];
    double sval[DFP_AXES];
    int sstatus[DFP_AXES], astatus[DFP_AXES];
    int stuck_watch[DFP_AXES];
    int n_stuck;
    double stuck_threshold;
    int64_t sat_since[DFP_AXES];
    int64_t trip_ticks, trip_tick;
    bool present;
    double ox, oy, ow, om, mu, gmu, g, fric, band, thick, pad;
    bool gripped, ever_gripped, engaged;
    bool slip;         /* gripped, but sliding along the pads in y */
    double voy, pdir;  /* the slipping object's y velocity; direction of the pads' force */
    double gdx, gdy, ref_x, ref_y, max_push;
    bool collision;
    bool touch_l, touch_r;
    double contact[2];
    int fi;
    int64_t next_fault, next_event;
} dfp_plant;

/* Parameters from a text file of `name value` lines (machine/_plant.py writes it).
 * Returns 0, or -1 with a message in err (at least 160 bytes). */
int dfp_load(dfp_params *p, const char *path, char *err, int errlen);
void dfp_init(dfp_plant *m, const dfp_params *p);

double dfp_read_position(const dfp_plant *m, int ch);
int dfp_position_status(const dfp_plant *m, int ch);
int dfp_read_touch(const dfp_plant *m, int ch, bool *left, bool *right);
int dfp_write_actuator(dfp_plant *m, int ch, double u);
int dfp_actuator_status(const dfp_plant *m, int ch);
void dfp_step(dfp_plant *m);
void dfp_channels(const dfp_plant *m, double out[DFP_NCHANNELS]);
const char *dfp_channel_name(int i);

double dfp_gaussian(uint64_t seed, uint64_t channel, uint64_t k);
double dfp_hypot(double a, double b); /* CPython 3.11 math.hypot, bit for bit */

/* For tests driving the plant from Python through ctypes. */
unsigned long dfp_sizeof_plant(void);
unsigned long dfp_sizeof_params(void);
double dfp_max_push(const dfp_plant *m);

#endif
