/* df_sim_all.c - the simulation runner, the program, its runtime, the simulator's HAL
 * and the plant as one translation unit, so that the compiler can inline the HAL and the
 * plant into the tick loop. It adds nothing: the build of these sources, faster. */
#if defined(__linux__) && !defined(_GNU_SOURCE)
#define _GNU_SOURCE /* before any system header: see dualflow_rt.c */
#endif
#include "df_plant.c"
#include "df_hal_sim.c"
#include "dualflow_rt.c"
#include "program.c"
#include "df_sim.c"
