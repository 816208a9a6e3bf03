/* dualflow_hal.h - the hardware-abstraction layer of generated Dualflow C programs.
 *
 * The generated code reaches the machine only through these functions: position
 * sensors, touch sensors and actuators by channel, plus their fault statuses. A target
 * implements them for its hardware; df_hal_sim.c implements them over the simulated
 * machine (df_plant.c), df_hal_stub.c is a template for real hardware.
 *
 * Status codes: 0 is fine; every other code is a device fault that the generated code
 * raises as a program error on the device element (DESIGN section 2.6). The simulator's
 * codes are
 *     1 sensor_dead  2 sensor_stuck  3 actuator_dead  4 actuator_saturated  5 end_stop
 * A return value < 0 from read_touch or write_actuator is a misuse of the channel (no
 * such sensor, a NaN command): the runner stops the run with an internal error.
 */
#ifndef DUALFLOW_HAL_H
#define DUALFLOW_HAL_H

#include <stdbool.h>

typedef struct df_hal df_hal; /* defined by the implementation */

/* the target's channels, opened once before the first tick (arg: the target's own
 * configuration, e.g. the simulator's plant parameter file); NULL on failure with a
 * message in err */
df_hal *df_hal_open(const char *arg, char *err, int errlen);
/* after step 5 of every tick (the simulator advances its plant; hardware: nothing) */
void df_hal_tick_end(df_hal *hal);

/* step 1 of a tick (sensors publish the plant's measurements at t_k) */
double df_hal_read_position(df_hal *hal, int channel);
int df_hal_position_status(df_hal *hal, int channel);
int df_hal_read_touch(df_hal *hal, int channel, bool *left, bool *right);
int df_hal_actuator_status(df_hal *hal, int channel);
/* step 5 (the committed actuator command, held until rewritten) */
int df_hal_write_actuator(df_hal *hal, int channel, double u);

#endif
