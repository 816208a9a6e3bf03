/* dualflow_rt.h - the runtime of generated Dualflow C programs.
 *
 * The generated program (program.c) provides its state (typed arrays, no heap), its
 * tables (threads, blocks, parts, commit entries, HAL bindings, error and event sites,
 * tasks) and its reaction functions; this runtime implements, from the tables alone,
 * what every program shares (DESIGN section 2.3):
 *
 *   step 1   sensors publish the plant's measurements (df_rt_sensors), device faults
 *   step 2-3 the tasks that are due run their threads (df_rt_react, or the workers
 *            of a multi-processor mapping, one POSIX thread per processor, a
 *            pthread barrier per tick)
 *   step 4   the commit (df_rt_commit): shared writes published, write conflicts,
 *            control requests (fork, start, abort, forward), thread ends
 *   step 5   actuators take the committed commands (df_rt_actuators)
 *
 * It is the C twin of the Python runtime (codegen/backends/python/runtime/dualflow_rt/
 * core.py): the same tables, the same order of every operation, so that both give the
 * same trace.
 */
#ifndef DUALFLOW_RT_H
#define DUALFLOW_RT_H

#include <pthread.h>
#include <stdbool.h>
#include <stdint.h>

#include "dualflow_hal.h"

#define DF_NEVER ((int64_t)1 << 62)
#define DF_RUNNING 0
#define DF_ENDED (-1)
#define DF_ERROR (-2)

/* thread status slots */
#define DF_ST_IDLE 0
#define DF_ST_RUN 1
#define DF_ST_END 2
#define DF_ST_ABORT 3

/* control requests */
#define DF_REQ_FORK 0
#define DF_REQ_START 1
#define DF_REQ_ABORT 2
#define DF_REQ_END 3
#define DF_REQ_FORWARD 4

/* kinds of typed slot arrays */
#define DF_K_REAL 0  /* double   r[] */
#define DF_K_INT 1   /* int32_t  i[]: INTEGER and enumeration data */
#define DF_K_CTL 2   /* int64_t  l[]: control (pc, wake-up ticks, status, errors) */
#define DF_K_BOOL 3  /* bool     b[] */
#define DF_K_CHAR 4  /* uint8_t  c[] */
#define DF_K_STR 5   /* char     s[] (offsets in the tables) */

#define DF_THREAD_DEVICE 0
#define DF_THREAD_FLOW 1
#define DF_THREAD_PATH 2

#define DF_HAL_POSITION 0
#define DF_HAL_TOUCH 1
#define DF_HAL_ACTUATOR 2

/* the errors an outcome lists (a log, not a capacity of the program: the count of the
 * errors seen goes on); every other size comes from the program (df_storage, program.h) */
#define DF_MAX_ERRORS 256

/* internal errors of a run (not program errors: the run cannot go on) */
#define DF_INT_QUEUE 1     /* a task queue overflowed */
#define DF_INT_HAL 2       /* a HAL call failed (no such channel, NaN command) */
#define DF_INT_UNCHECKED 3 /* a checked operation failed outside an Attempt */
#define DF_INT_THREADS 4   /* the worker threads could not be started */

typedef struct {
    uint8_t kind;
    int32_t idx;
} df_ref;

typedef struct {
    const char *path;
    int kind;
    int period, phase;
    int32_t status, wake, nextwake; /* l[] */
    int32_t err[3], mail[3];        /* l[]: site, tick, via */
    int block, part, starter, user, flow_part, task;
    int ndesc;
    const int *desc;
} df_thread_decl;

typedef struct {
    int join_first;
    int npaths;
    const int *paths;
    int owner;
    int32_t status, count, err[3]; /* l[] */
} df_block_decl;

typedef struct {
    int32_t result, err[3]; /* l[] */
    int nthreads;
    const int *threads;
    int waiter;
} df_part_decl;

typedef struct {
    int thread;
    df_ref shadow, committed;
    int nothers;
    const df_ref *others;
    int target;        /* dense number of the committed slot (write-conflict detection) */
    int conflict_site; /* its write-conflict error site, or -1 */
} df_commit_decl;

typedef struct {
    int kind; /* DF_HAL_POSITION, DF_HAL_TOUCH, DF_HAL_ACTUATOR */
    int channel;
    int right; /* touch: 1 for the right sensor */
    df_ref slot;
    int site;
    int user;
    int nsites;
    const int *site_status, *site_id; /* fault status -> its error site */
} df_hal_decl;

typedef struct {
    const char *code, *element, *ref;
} df_error_decl;

typedef struct {
    const char *element, *port;
    int thread;
} df_event_decl;

typedef struct {
    const char *name;
    int period, phase, priority, processor;
    int32_t wake;  /* l[] */
    int32_t dirty; /* l[]: set at a wake-up by the runtime (the task's scan is by release
                    * groups, docs/codegen_c.md); -1: the task has no groups */
} df_task_decl;

typedef struct df_prog df_prog;
typedef void (*df_fn)(df_prog *P, int64_t k);

typedef struct {
    const char *name, *mapping;
    double tick;
    int root, program_part, program_flow;
    int nr, ni, nl, nb, nc, ns;
    int nthreads, nblocks, nparts, ncommit, nhal, nerrors, nevents, ntasks, processors;
    int ntargets; /* committed slots written through shadows */
    const df_thread_decl *threads;
    const df_block_decl *blocks;
    const df_part_decl *parts;
    const df_commit_decl *commit;
    const df_hal_decl *hal;
    const df_error_decl *errors;
    const df_event_decl *events;
    const df_task_decl *tasks;
    const df_fn *start;
    const df_fn *task_fn;
    void (*init)(df_prog *P);
    /* one tick but the plant step, straight-line (generated): 0, 1 the program has
     * finished, -1 an internal error; `recording`: every sensor publishes, for a trace */
    int (*tick_fn)(df_prog *P, df_hal *hal, int64_t k, int recording);
    int (*initial_commands)(df_prog *P, df_hal *hal);
    int (*zero_commands)(df_prog *P, df_hal *hal); /* the safe stop (generated) */
    int ntrace;
    const df_ref *trace;
    const char *const *trace_names;
    const uint8_t *trace_kinds; /* language kind per traced channel: DF_K_* */
    int qcap;                   /* capacity of each task queue */
} df_tables;

typedef struct {
    int32_t issuer, kind, a0, a1;
} df_req;

typedef struct {
    int nreq, nlog, nev;
    df_req *req;
    int32_t *log;
    int32_t *ev;
} df_queue;

typedef struct {
    int32_t site, thread;
    int64_t tick, via;
} df_err;

typedef struct df_workers df_workers;

/* one worker thread of a multi-processor mapping (processor 1..N-1): it runs the due
 * tasks of its processor in priority order between the barriers of a tick */
typedef struct {
    pthread_t thread;
    int processor;
} df_worker;

struct df_prog {
    const df_tables *T;
    double *r;
    int32_t *i;
    int64_t *l;
    bool *b;
    uint8_t *c;
    char *s;
    const int32_t *s_off; /* string slot -> offset into s; capacity = next offset - 1 */
    df_queue *q;          /* one per task */
    /* scratch of the commit, sized by the generated program */
    df_req *scratch_req;
    int32_t *scratch_log;
    int32_t *count; /* nthreads + 1 */
    int64_t *target_tick;
    int32_t *target_writer;
    int64_t k;
    /* errors seen, in order (for the outcome) */
    int nerr;
    df_err errs[DF_MAX_ERRORS];
    int nlate;
    df_err late;
    int has_end;
    int64_t end_tick;
    int64_t end_code;
    int has_perr;
    df_err perr;
    int internal;      /* DF_INT_*, 0: none */
    int internal_site; /* for DF_INT_UNCHECKED */
    /* the trace of control-flow events (tick, site) */
    int64_t *ev_tick;
    int32_t *ev_site;
    long ev_cap, nev;
    int ev_overflow;
    /* HAL: last status of each binding, last command of each actuator (nhal each) */
    int *hal_status;
    double *hal_u;
    /* the safe stop (docs/runtime.md): the tick `halt` in which the program's flow ended
     * with an error (DF_NEVER: not yet); from its step 5 on every actuator is held at
     * zero, for `hold` more ticks, then the run ends; `finished`: df_rt_tick returned 1 */
    int64_t halt, hold;
    int finished;
    /* measured execution time of the tasks (ns), when `measure` */
    int measure;
    int realtime; /* workers under SCHED_FIFO, pinned to their processor's CPU (df_rt_main.c) */
    int64_t *task_max_ns, *task_sum_ns, *task_n; /* ntasks each */
    /* the workers of a multi-processor mapping: one per processor 1..N-1 */
    df_workers *workers;
    df_worker *worker; /* processors - 1 of them (df_storage) */
    long *native_id;   /* per processor */
    long *task_tid;    /* per task: the kernel thread that ran it first */
};

/* ---- for the generated code ---- */
void df_log(df_prog *P, int task, int32_t entry);
void df_request(df_prog *P, int task, int32_t issuer, int32_t kind, int64_t a0, int64_t a1);
void df_event(df_prog *P, int task, int32_t event);
void df_unchecked(df_prog *P, int64_t site);
/* a STRING store: at most cap - 1 characters, the rest zero */
void df_str_set(char *dst, int cap, const char *src);

/* checked operations of the expression language (blocks/_expr.py): each returns false
 * when the operation fails (the caller raises its error site) */
bool df_add_i32(int32_t *out, int32_t a, int32_t b);
bool df_sub_i32(int32_t *out, int32_t a, int32_t b);
bool df_mul_i32(int32_t *out, int32_t a, int32_t b);
bool df_neg_i32(int32_t *out, int32_t a);
bool df_abs_i32(int32_t *out, int32_t a);
bool df_div_i32(int32_t *out, int32_t a, int32_t b);
bool df_mod_i32(int32_t *out, int32_t a, int32_t b);
bool df_to_i32(int32_t *out, int64_t v);
bool df_rdiv(double *out, double a, double b);
bool df_sqrt(double *out, double x);
bool df_ln(double *out, double x);
bool df_trunc(int32_t *out, double x);
int64_t df_floordiv(int64_t a, int64_t b);

/* ---- for the runners ---- */
void df_rt_init(df_prog *P);
void df_rt_start(df_prog *P);
/* a device fault seen by the HAL at step 1 of tick k (binding: index into the HAL table) */
void df_rt_fault(df_prog *P, int64_t k, int binding, int status);
int df_rt_actuators_init(df_prog *P, df_hal *hal);
void df_rt_run_task(df_prog *P, int task, int64_t k);
void df_rt_parallel(df_prog *P, int64_t k);
int df_rt_pending(const df_prog *P);
void df_rt_commit(df_prog *P, int64_t k);
bool df_rt_finished(const df_prog *P);
/* the hold of the safe stop, in ticks (default 0) */
void df_rt_set_hold(df_prog *P, int64_t ticks);
double df_rt_slot(const df_prog *P, df_ref ref);
/* one whole tick but the plant step: 0, 1 the program has finished (or the hold of
 * the safe stop is over), -1 an internal error. From step 5 of tick `halt` on it writes
 * 0 to every actuator instead of the program's commands. */
int df_rt_tick(df_prog *P, df_hal *hal, int64_t k, int recording);

/* multi-processor mappings: one POSIX thread per task of processors 1..N-1; processor
 * 0's tasks run on the caller, which also publishes, commits and drives the actuators */
int df_workers_start(df_prog *P);
void df_workers_stop(df_prog *P);
long df_native_thread_id(void);

/* the outcome, as the Python runtime's Program.outcome() */
typedef struct {
    int done;      /* 1 done, 0 error */
    int has_error; /* error site/tick/via valid */
    df_err error;
    const char *code; /* when the error is not a site: terminal, timeout */
    int has_end;
    int64_t end_tick;
} df_outcome;
void df_rt_outcome(const df_prog *P, df_outcome *out);

#endif
