/* df_hal_sim.c - the HAL of dualflow_hal.h over the simulated machine (df_plant.c). */
#include "df_hal_sim.h"

#include <stddef.h>

df_hal *df_hal_open(const char *arg, char *err, int errlen)
{
    static df_hal hal;
    static dfp_params params;
    if (dfp_load(&params, arg, err, errlen) != 0) {
        return NULL;
    }
    dfp_init(&hal.plant, &params);
    return &hal;
}

void df_hal_tick_end(df_hal *hal)
{
    dfp_step(&hal->plant);
}

double df_hal_read_position(df_hal *hal, int channel)
{
    return dfp_read_position(&hal->plant, channel);
}

int df_hal_position_status(df_hal *hal, int channel)
{
    return dfp_position_status(&hal->plant, channel);
}

int df_hal_read_touch(df_hal *hal, int channel, bool *left, bool *right)
{
    return dfp_read_touch(&hal->plant, channel, left, right);
}

int df_hal_actuator_status(df_hal *hal, int channel)
{
    return dfp_actuator_status(&hal->plant, channel);
}

int df_hal_write_actuator(df_hal *hal, int channel, double u)
{
    return dfp_write_actuator(&hal->plant, channel, u);
}
