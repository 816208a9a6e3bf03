/* df_hal_stub.c - a template of dualflow_hal.h for real hardware: replace the bodies
 * with the target's I/O (ADC/encoder reads, DAC/PWM writes, drive status words). As it
 * stands every sensor reads 0 and every command is dropped, so that the real-time
 * runner can be built and smoke-tested without hardware. */
#include "dualflow_hal.h"

struct df_hal {
    double last_command[16];
};

double df_hal_read_position(df_hal *hal, int channel)
{
    (void)hal;
    (void)channel;
    return 0.0;
}

int df_hal_position_status(df_hal *hal, int channel)
{
    (void)hal;
    (void)channel;
    return 0;
}

int df_hal_read_touch(df_hal *hal, int channel, bool *left, bool *right)
{
    (void)hal;
    (void)channel;
    *left = false;
    *right = false;
    return 0;
}

int df_hal_actuator_status(df_hal *hal, int channel)
{
    (void)hal;
    (void)channel;
    return 0;
}

int df_hal_write_actuator(df_hal *hal, int channel, double u)
{
    if (u != u) {
        return -10;
    }
    if (channel >= 0 && channel < 16) {
        hal->last_command[channel] = u;
    }
    return 0;
}

df_hal *df_hal_open(const char *arg, char *err, int errlen)
{
    static df_hal hal;
    (void)arg;
    (void)err;
    (void)errlen;
    return &hal;
}

void df_hal_tick_end(df_hal *hal)
{
    (void)hal;
}
