/* df_hal_sim.h - the simulation target's HAL: the channels are those of the plant. */
#ifndef DF_HAL_SIM_H
#define DF_HAL_SIM_H

#include "df_plant.h"
#include "dualflow_hal.h"

struct df_hal {
    dfp_plant plant;
};

#endif
