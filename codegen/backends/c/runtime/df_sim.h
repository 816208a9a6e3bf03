/* df_sim.h - the simulation runner: a generated program stepping with the simulated
 * machine, the whole loop in C. One call runs every tick (df_sim_run); the trace goes to
 * buffers the caller preallocated (from Python: numpy arrays through ctypes). */
#ifndef DF_SIM_H
#define DF_SIM_H

#include <stdint.h>

#include "dualflow_rt.h"

/* load the plant parameters, bind and start the program; 0, or -1 (message in err) */
int df_sim_open(const char *params, char *err, int errlen);
/* run up to `ticks` ticks from the current one, stopping when the program has finished.
 * trace: NULL, or rows of df_sim_columns() doubles per tick (the program's channels,
 * then the plant's). Control-flow events go to ev_tick/ev_site (ev_cap of them).
 * Returns the ticks run in this call, or -1 after an internal error (df_sim_internal). */
long df_sim_run(long ticks, double *trace, int64_t *ev_tick, int32_t *ev_site, long ev_cap);
int df_sim_columns(void);
long df_sim_default_ticks(void); /* the scenario's run length */
int df_sim_program_columns(void);
const char *df_sim_column_name(int i);
int df_sim_column_kind(int i); /* DF_K_* of dualflow_rt.h; plant channels: DF_K_REAL */
void df_sim_set_measure(int on);
/* the hold of the safe stop in ticks (after df_sim_open); the tick it began, or -1 */
void df_sim_set_hold(long ticks);
long df_sim_halt(void);
int df_sim_set_multi(int on); /* run a multi-processor mapping on POSIX threads (default) */
double df_sim_loop_seconds(void);
long df_sim_events(void);
int df_sim_events_overflow(void);
int df_sim_internal(void);
int df_sim_internal_site(void);
/* outcome: out[0] done, [1] has_error, [2] site, [3] tick, [4] via, [5] thread,
 * [6] has_end, [7] end_tick; the code of a non-site error (terminal, timeout) or "" */
const char *df_sim_outcome(int64_t out[8]);
int df_sim_nerrors(void);
void df_sim_error(int i, int64_t out[4]); /* site, tick, via, thread */
const char *df_sim_error_code(int site);
const char *df_sim_error_element(int site);
/* plant at the end: present, x, y, fingers, u0, u1, u2, max_push */
void df_sim_final(double out[8]);
int df_sim_processors(void);
long df_sim_native_id(int processor);
void df_sim_task_times(int task, int64_t out[3]); /* max ns, sum ns, releases */
int df_sim_ntasks(void);
long df_sim_task_thread(int task); /* kernel thread id that ran the task, 0: never ran */
const char *df_sim_task_name(int task);
unsigned long df_sim_storage_bytes(void);
df_prog *df_sim_prog(void);

#endif
