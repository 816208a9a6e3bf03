/* df_sim.c - the simulation runner (see df_sim.h): DESIGN section 2.3 tick by tick,
 * the program against the C plant, exactly the loop of the Python back end's
 * `simulate`: sensors, tasks, commit, actuators, trace row, plant step. */
#include "df_sim.h"

#include <stdio.h>
#include <string.h>
#include <time.h>

#include "df_hal_sim.h"
#include "dualflow_rt.h"
#include "program.h"

static df_storage sim_storage;
static df_prog sim_prog;
static df_hal sim_hal;
static dfp_params sim_params;
static int64_t tick_now;
static double loop_seconds;
static int multi = 1;
static int started;

int df_sim_open(const char *path, char *err, int errlen)
{
    if (dfp_load(&sim_params, path, err, errlen) != 0) {
        return -1;
    }
    if (sim_params.tick != DF_PROGRAM.tick) {
        (void)snprintf(err, (size_t)errlen, "the scenario's tick (%g s) differs from the program's (%g s)",
                       sim_params.tick, DF_PROGRAM.tick);
        return -1;
    }
    dfp_init(&sim_hal.plant, &sim_params);
    df_program_bind(&sim_prog, &sim_storage);
    df_rt_init(&sim_prog);
    df_rt_set_hold(&sim_prog, (int64_t)(0.5 / sim_params.tick + 0.5)); /* the scenario default */
    df_rt_start(&sim_prog);
    tick_now = 0;
    loop_seconds = 0.0;
    started = 0;
    return 0;
}

static double seconds(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

long df_sim_run(long ticks, double *trace, int64_t *ev_tick, int32_t *ev_site, long ev_cap)
{
    const int ncols = df_sim_columns();
    const int nprog = DF_PROGRAM.ntrace;
    long n = 0;
    int rc = 0;
    double t0;
    sim_prog.ev_tick = ev_tick;
    sim_prog.ev_site = ev_site;
    sim_prog.ev_cap = ev_tick != NULL && ev_site != NULL ? ev_cap : 0;
    sim_prog.nev = 0;
    if (!started) {
        if (df_rt_actuators_init(&sim_prog, &sim_hal) < 0) {
            return -1;
        }
        started = 1;
    }
    if (multi && DF_PROGRAM.processors > 1 && df_workers_start(&sim_prog) < 0) {
        return -1;
    }
    t0 = seconds();
    while (n < ticks && !df_rt_finished(&sim_prog)) {
        int64_t k = tick_now;
        rc = df_rt_tick(&sim_prog, &sim_hal, k, trace != NULL);
        if (rc < 0) {
            break;
        }
        if (trace != NULL) {
            double *row = trace + (long)ncols * n;
            int j;
            for (j = 0; j < nprog; j++) {
                row[j] = df_rt_slot(&sim_prog, DF_PROGRAM.trace[j]);
            }
            dfp_channels(&sim_hal.plant, row + nprog);
        }
        dfp_step(&sim_hal.plant);
        tick_now = k + 1;
        n++;
        if (rc == 1) {
            break;
        }
    }
    loop_seconds += seconds() - t0;
    df_workers_stop(&sim_prog);
    return rc < 0 ? -1 : n;
}

long df_sim_default_ticks(void)
{
    return (long)sim_params.ticks;
}

df_prog *df_sim_prog(void)
{
    return &sim_prog;
}

int df_sim_columns(void)
{
    return DF_PROGRAM.ntrace + DFP_NCHANNELS;
}

int df_sim_program_columns(void)
{
    return DF_PROGRAM.ntrace;
}

const char *df_sim_column_name(int i)
{
    if (i < 0) {
        return "";
    }
    if (i < DF_PROGRAM.ntrace) {
        return DF_PROGRAM.trace_names[i];
    }
    return dfp_channel_name(i - DF_PROGRAM.ntrace);
}

int df_sim_column_kind(int i)
{
    if (i >= 0 && i < DF_PROGRAM.ntrace) {
        return DF_PROGRAM.trace_kinds[i];
    }
    return DF_K_REAL;
}

void df_sim_set_hold(long ticks)
{
    df_rt_set_hold(&sim_prog, (int64_t)ticks);
}

long df_sim_halt(void)
{
    return sim_prog.halt == DF_NEVER ? -1 : (long)sim_prog.halt;
}

void df_sim_set_measure(int on)
{
    sim_prog.measure = on;
}

int df_sim_set_multi(int on)
{
    multi = on;
    return DF_PROGRAM.processors;
}

double df_sim_loop_seconds(void)
{
    return loop_seconds;
}

long df_sim_events(void)
{
    return sim_prog.nev;
}

int df_sim_events_overflow(void)
{
    return sim_prog.ev_overflow;
}

int df_sim_internal(void)
{
    return sim_prog.internal;
}

int df_sim_internal_site(void)
{
    return sim_prog.internal_site;
}

const char *df_sim_outcome(int64_t out[8])
{
    df_outcome o;
    df_rt_outcome(&sim_prog, &o);
    out[0] = o.done;
    out[1] = o.has_error;
    out[2] = o.error.site;
    out[3] = o.error.tick;
    out[4] = o.error.via;
    out[5] = o.error.thread;
    out[6] = o.has_end;
    out[7] = o.end_tick;
    return o.code != NULL ? o.code : "";
}

int df_sim_nerrors(void)
{
    return sim_prog.nerr;
}

void df_sim_error(int i, int64_t out[4])
{
    const df_err *e = &sim_prog.errs[i];
    out[0] = e->site;
    out[1] = e->tick;
    out[2] = e->via;
    out[3] = e->thread;
}

const char *df_sim_error_code(int site)
{
    return site >= 0 && site < DF_PROGRAM.nerrors ? DF_PROGRAM.errors[site].code : "";
}

const char *df_sim_error_element(int site)
{
    return site >= 0 && site < DF_PROGRAM.nerrors ? DF_PROGRAM.errors[site].element : "";
}

void df_sim_final(double out[8])
{
    const dfp_plant *m = &sim_hal.plant;
    out[0] = m->present ? 1.0 : 0.0;
    out[1] = m->ox;
    out[2] = m->oy;
    out[3] = m->x[2];
    out[4] = m->u[0];
    out[5] = m->u[1];
    out[6] = m->u[2];
    out[7] = m->max_push;
}

int df_sim_processors(void)
{
    return DF_PROGRAM.processors;
}

long df_sim_native_id(int processor)
{
    return processor >= 0 && processor < DF_PROGRAM.processors ? sim_prog.native_id[processor] : 0;
}

void df_sim_task_times(int task, int64_t out[3])
{
    out[0] = sim_prog.task_max_ns[task];
    out[1] = sim_prog.task_sum_ns[task];
    out[2] = sim_prog.task_n[task];
}

long df_sim_task_thread(int task)
{
    return task >= 0 && task < DF_PROGRAM.ntasks ? sim_prog.task_tid[task] : 0;
}

int df_sim_ntasks(void)
{
    return DF_PROGRAM.ntasks;
}

const char *df_sim_task_name(int task)
{
    return task >= 0 && task < DF_PROGRAM.ntasks ? DF_PROGRAM.tasks[task].name : "";
}

unsigned long df_sim_storage_bytes(void)
{
    return (unsigned long)(sizeof sim_storage + sizeof sim_prog + sizeof sim_hal);
}
