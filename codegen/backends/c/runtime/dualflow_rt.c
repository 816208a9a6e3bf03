/* dualflow_rt.c - the runtime of generated Dualflow C programs (see dualflow_rt.h).
 * Every function mirrors the method of the same name of the Python runtime's Program
 * (codegen/backends/python/runtime/dualflow_rt/core.py). */
#if defined(__linux__) && !defined(_GNU_SOURCE)
#define _GNU_SOURCE /* syscall(SYS_gettid): the kernel's thread id, for the runner's report */
#endif
#include "dualflow_rt.h"

#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#if defined(__linux__)
#include <sys/syscall.h>
#endif

/* ------------------------------------------------------------------ checked ops */

bool df_to_i32(int32_t *out, int64_t v)
{
    if (v < INT32_MIN || v > INT32_MAX) {
        return false;
    }
    *out = (int32_t)v;
    return true;
}

bool df_add_i32(int32_t *out, int32_t a, int32_t b)
{
    return df_to_i32(out, (int64_t)a + (int64_t)b);
}

bool df_sub_i32(int32_t *out, int32_t a, int32_t b)
{
    return df_to_i32(out, (int64_t)a - (int64_t)b);
}

bool df_mul_i32(int32_t *out, int32_t a, int32_t b)
{
    return df_to_i32(out, (int64_t)a * (int64_t)b);
}

bool df_neg_i32(int32_t *out, int32_t a)
{
    return df_to_i32(out, -(int64_t)a);
}

bool df_abs_i32(int32_t *out, int32_t a)
{
    return df_to_i32(out, a < 0 ? -(int64_t)a : (int64_t)a);
}

/* C99 division: truncation toward zero; INT_MIN DIV -1 overflows (an error) */
bool df_div_i32(int32_t *out, int32_t a, int32_t b)
{
    if (b == 0) {
        return false;
    }
    return df_to_i32(out, (int64_t)a / (int64_t)b);
}

/* the remainder has the dividend's sign; INT_MIN MOD -1 = 0 */
bool df_mod_i32(int32_t *out, int32_t a, int32_t b)
{
    if (b == 0) {
        return false;
    }
    if (b == -1) {
        *out = 0;
        return true;
    }
    *out = a % b;
    return true;
}

bool df_rdiv(double *out, double a, double b)
{
    if (b == 0.0) {
        return false;
    }
    *out = a / b;
    return true;
}

bool df_sqrt(double *out, double x)
{
    if (x < 0.0) {
        return false;
    }
    *out = sqrt(x);
    return true;
}

bool df_ln(double *out, double x)
{
    if (x <= 0.0) {
        return false;
    }
    *out = log(x);
    return true;
}

bool df_trunc(int32_t *out, double x)
{
    double t;
    if (!isfinite(x)) {
        return false;
    }
    t = trunc(x);
    if (t < -2147483648.0 || t > 2147483647.0) {
        return false;
    }
    *out = (int32_t)t;
    return true;
}

int64_t df_floordiv(int64_t a, int64_t b)
{
    int64_t q = a / b;
    if ((a % b != 0) && ((a < 0) != (b < 0))) {
        q -= 1;
    }
    return q;
}

/* ------------------------------------------------------------------ queues */

void df_log(df_prog *P, int task, int32_t entry)
{
    df_queue *q = &P->q[task];
    if (q->nlog >= P->T->qcap) {
        P->internal = DF_INT_QUEUE;
        return;
    }
    q->log[q->nlog++] = entry;
}

void df_request(df_prog *P, int task, int32_t issuer, int32_t kind, int64_t a0, int64_t a1)
{
    df_queue *q = &P->q[task];
    df_req *r;
    if (q->nreq >= P->T->qcap) {
        P->internal = DF_INT_QUEUE;
        return;
    }
    r = &q->req[q->nreq++];
    r->issuer = issuer;
    r->kind = kind;
    r->a0 = (int32_t)a0;
    r->a1 = (int32_t)a1;
}

void df_event(df_prog *P, int task, int32_t event)
{
    df_queue *q = &P->q[task];
    if (q->nev >= P->T->qcap) {
        P->internal = DF_INT_QUEUE;
        return;
    }
    q->ev[q->nev++] = event;
}

void df_unchecked(df_prog *P, int64_t site)
{
    P->internal = DF_INT_UNCHECKED;
    P->internal_site = (int)site;
}

void df_str_set(char *dst, int cap, const char *src)
{
    int i = 0;
    if (dst == src) {
        return;
    }
    for (; i < cap - 1 && src[i] != 0; i++) {
        dst[i] = src[i];
    }
    for (; i < cap; i++) {
        dst[i] = 0;
    }
}

/* ------------------------------------------------------------------ slots */

double df_rt_slot(const df_prog *P, df_ref ref)
{
    switch (ref.kind) {
    case DF_K_REAL:
        return P->r[ref.idx];
    case DF_K_INT:
        return (double)P->i[ref.idx];
    case DF_K_CTL:
        return (double)P->l[ref.idx];
    case DF_K_BOOL:
        return P->b[ref.idx] ? 1.0 : 0.0;
    case DF_K_CHAR:
        return (double)P->c[ref.idx];
    default:
        return 0.0;
    }
}

static void copy_slot(df_prog *P, df_ref dst, df_ref src)
{
    switch (dst.kind) {
    case DF_K_REAL:
        P->r[dst.idx] = P->r[src.idx];
        break;
    case DF_K_INT:
        P->i[dst.idx] = P->i[src.idx];
        break;
    case DF_K_CTL:
        P->l[dst.idx] = P->l[src.idx];
        break;
    case DF_K_BOOL:
        P->b[dst.idx] = P->b[src.idx];
        break;
    case DF_K_CHAR:
        P->c[dst.idx] = P->c[src.idx];
        break;
    case DF_K_STR: {
        int32_t cap = P->s_off[dst.idx + 1] - P->s_off[dst.idx];
        memcpy(P->s + P->s_off[dst.idx], P->s + P->s_off[src.idx], (size_t)cap);
        break;
    }
    default:
        break;
    }
}

/* ------------------------------------------------------------------ wake-ups */

static void wake_task(df_prog *P, int t, int64_t at)
{
    const df_task_decl *task = &P->T->tasks[P->T->threads[t].task];
    if (at < P->l[task->wake]) {
        P->l[task->wake] = at;
    }
    if (task->dirty >= 0) {
        P->l[task->dirty] = 1; /* the task scans every release group once */
    }
}

/* thread t reacts at the next tick of its grid after k */
static void wake(df_prog *P, int t, int64_t k)
{
    const df_thread_decl *th = &P->T->threads[t];
    int64_t p = th->period, ph = th->phase;
    int64_t nxt = k + 1;
    if (p > 1) {
        nxt = nxt <= ph ? ph : ph + (-df_floordiv(-(nxt - ph), p)) * p;
    }
    if (nxt < P->l[th->wake]) {
        P->l[th->wake] = nxt;
    }
    wake_task(P, t, nxt);
}

/* a fault published at step 1 of tick k: the user reacts in this tick */
static void wake_now(df_prog *P, int t, int64_t k)
{
    const df_thread_decl *th = &P->T->threads[t];
    if (th->period > 1) {
        wake(P, t, k - 1);
        return;
    }
    if (k < P->l[th->wake]) {
        P->l[th->wake] = k;
    }
    wake_task(P, t, k);
}

/* ------------------------------------------------------------------ errors */

static void note_error(df_prog *P, int64_t site, int64_t tick, int64_t via, int thread)
{
    int i;
    df_err *e;
    if (site < 0) {
        return;
    }
    for (i = 0; i < P->nerr; i++) {
        if (P->errs[i].site == site && P->errs[i].tick == tick) {
            return;
        }
    }
    if (P->nerr >= DF_MAX_ERRORS) {
        return; /* the outcome only needs the first ones; the count says more were seen */
    }
    e = &P->errs[P->nerr++];
    e->site = (int32_t)site;
    e->tick = tick;
    e->via = via;
    e->thread = thread;
}

/* an asynchronous error for thread `user`: in its mailbox, raised at its next reaction */
static void deliver(df_prog *P, int user, int64_t site, int64_t tick, int64_t via, int64_t k, int now)
{
    const df_thread_decl *th = &P->T->threads[user];
    int64_t st = P->l[th->status];
    note_error(P, site, tick, via, user);
    if (st == DF_ST_END || st == DF_ST_ABORT) {
        if (P->nlate == 0) {
            P->late.site = (int32_t)site;
            P->late.tick = tick;
            P->late.via = via;
            P->late.thread = user;
        }
        P->nlate++;
        return;
    }
    if (P->l[th->mail[0]] >= 0) {
        return; /* one pending error at a time: the first one wins */
    }
    P->l[th->mail[0]] = site;
    P->l[th->mail[1]] = tick;
    P->l[th->mail[2]] = via;
    if (st == DF_ST_RUN) {
        if (now) {
            wake_now(P, user, k);
        } else {
            wake(P, user, k);
        }
    }
}

static void fault(df_prog *P, int64_t k, int binding, int status)
{
    const df_hal_decl *h = &P->T->hal[binding];
    int site = h->site, i;
    for (i = 0; i < h->nsites; i++) {
        if (h->site_status[i] == status) {
            site = h->site_id[i];
        }
    }
    deliver(P, h->user, site, k, -1, k, 1);
}

/* ------------------------------------------------------------------ threads */

static void start_thread(df_prog *P, int t, int64_t k)
{
    const df_thread_decl *th = &P->T->threads[t];
    int64_t w, p = th->period, ph = th->phase;
    P->l[th->status] = DF_ST_RUN;
    P->l[th->err[0]] = -1;
    P->T->start[t](P, k);
    w = P->l[th->wake];
    if (p > 1 && w < DF_NEVER && (w - ph) % p != 0) {
        w = ph + (-df_floordiv(-(w - ph), p)) * p;
        P->l[th->wake] = w;
    }
    wake_task(P, t, w);
}

static void abort_one(df_prog *P, int x)
{
    const df_thread_decl *th = &P->T->threads[x];
    if (P->l[th->status] == DF_ST_RUN) {
        P->l[th->status] = DF_ST_ABORT;
        P->l[th->wake] = DF_NEVER;
        if (P->l[th->mail[0]] >= 0) {
            note_error(P, P->l[th->mail[0]], P->l[th->mail[1]], P->l[th->mail[2]], x);
            P->l[th->mail[0]] = -1;
        }
    }
}

static void abort_thread(df_prog *P, int t)
{
    const df_thread_decl *th = &P->T->threads[t];
    int i;
    abort_one(P, t);
    for (i = 0; i < th->ndesc; i++) {
        abort_one(P, th->desc[i]);
    }
}

static void conflict(df_prog *P, int64_t k, const df_commit_decl *c)
{
    if (c->conflict_site < 0) {
        return;
    }
    deliver(P, P->T->program_flow, c->conflict_site, k, -1, k, 0);
}

/* ------------------------------------------------------------------ the commit */

int df_rt_pending(const df_prog *P)
{
    int t;
    for (t = 0; t < P->T->ntasks; t++) {
        const df_queue *q = &P->q[t];
        if (q->nreq || q->nlog || q->nev) {
            return 1;
        }
    }
    return 0;
}

typedef struct {
    int32_t thread, code;
} end_req;

static int end_class(int32_t code)
{
    return code == DF_ERROR ? 0 : code > 0 ? 1 : 2;
}

void df_rt_commit(df_prog *P, int64_t k)
{
    const df_tables *T = P->T;
    int nthreads = T->nthreads, t, i, n, sorted;
    int32_t *count = P->count, prev;
    end_req ends[256];
    int nends = 0;
    /* 1. shared writes, by thread (a stable counting sort: the same order whatever the
     * mapping put the threads in; entries already in thread order, as one task logs
     * them, are taken as they are: the sort would keep that order) */
    n = 0;
    sorted = 1;
    prev = 0;
    for (t = 0; t < T->ntasks; t++) {
        const df_queue *q = &P->q[t];
        for (i = 0; i < q->nlog; i++) {
            int32_t th = T->commit[q->log[i]].thread;
            sorted = sorted && th >= prev;
            prev = th;
        }
        n += q->nlog;
    }
    if (n) {
        if (sorted) {
            n = 0;
            for (t = 0; t < T->ntasks; t++) {
                df_queue *q = &P->q[t];
                for (i = 0; i < q->nlog; i++) {
                    P->scratch_log[n++] = q->log[i];
                }
                q->nlog = 0;
            }
        } else {
            memset(count, 0, sizeof(int32_t) * (size_t)(nthreads + 1));
            for (t = 0; t < T->ntasks; t++) {
                const df_queue *q = &P->q[t];
                for (i = 0; i < q->nlog; i++) {
                    count[T->commit[q->log[i]].thread + 1]++;
                }
            }
            for (i = 0; i < nthreads; i++) {
                count[i + 1] += count[i];
            }
            for (t = 0; t < T->ntasks; t++) {
                df_queue *q = &P->q[t];
                for (i = 0; i < q->nlog; i++) {
                    int32_t e = q->log[i];
                    P->scratch_log[count[T->commit[e].thread]++] = e;
                }
                q->nlog = 0;
            }
        }
        for (i = 0; i < n; i++) {
            const df_commit_decl *c = &T->commit[P->scratch_log[i]];
            int j;
            if (P->target_tick[c->target] == k) {
                if (P->target_writer[c->target] != c->thread) {
                    conflict(P, k, c);
                    continue;
                }
            } else {
                P->target_tick[c->target] = k;
                P->target_writer[c->target] = c->thread;
            }
            if (c->committed.kind == DF_K_REAL && c->shadow.kind == DF_K_REAL) {
                P->r[c->committed.idx] = P->r[c->shadow.idx]; /* the common case, inline */
            } else {
                copy_slot(P, c->committed, c->shadow);
            }
            for (j = 0; j < c->nothers; j++) {
                if (c->others[j].kind == DF_K_REAL && c->committed.kind == DF_K_REAL) {
                    P->r[c->others[j].idx] = P->r[c->committed.idx];
                } else {
                    copy_slot(P, c->others[j], c->committed);
                }
            }
        }
    }
    /* events, for the trace (by the thread that took the transition) */
    n = 0;
    sorted = 1;
    prev = 0;
    for (t = 0; t < T->ntasks; t++) {
        const df_queue *q = &P->q[t];
        for (i = 0; i < q->nev; i++) {
            int32_t th = (int32_t)T->events[q->ev[i]].thread;
            sorted = sorted && th >= prev;
            prev = th;
        }
        n += q->nev;
    }
    if (n) {
        if (sorted) {
            n = 0;
            for (t = 0; t < T->ntasks; t++) {
                df_queue *q = &P->q[t];
                for (i = 0; i < q->nev; i++) {
                    P->scratch_log[n++] = q->ev[i];
                }
                q->nev = 0;
            }
        } else {
            memset(count, 0, sizeof(int32_t) * (size_t)(nthreads + 1));
            for (t = 0; t < T->ntasks; t++) {
                const df_queue *q = &P->q[t];
                for (i = 0; i < q->nev; i++) {
                    count[T->events[q->ev[i]].thread + 1]++;
                }
            }
            for (i = 0; i < nthreads; i++) {
                count[i + 1] += count[i];
            }
            for (t = 0; t < T->ntasks; t++) {
                df_queue *q = &P->q[t];
                for (i = 0; i < q->nev; i++) {
                    int32_t e = q->ev[i];
                    P->scratch_log[count[T->events[e].thread]++] = e;
                }
                q->nev = 0;
            }
        }
        for (i = 0; i < n; i++) {
            if (P->nev < P->ev_cap) {
                P->ev_tick[P->nev] = k;
                P->ev_site[P->nev] = P->scratch_log[i];
                P->nev++;
            } else {
                P->ev_overflow = 1;
            }
        }
    }
    /* 2. control requests, by issuing thread */
    n = 0;
    sorted = 1;
    prev = 0;
    for (t = 0; t < T->ntasks; t++) {
        const df_queue *q = &P->q[t];
        for (i = 0; i < q->nreq; i++) {
            sorted = sorted && q->req[i].issuer >= prev;
            prev = q->req[i].issuer;
        }
        n += q->nreq;
    }
    if (!n) {
        return;
    }
    if (sorted) {
        n = 0;
        for (t = 0; t < T->ntasks; t++) {
            df_queue *q = &P->q[t];
            for (i = 0; i < q->nreq; i++) {
                P->scratch_req[n++] = q->req[i];
            }
            q->nreq = 0;
        }
    } else {
        memset(count, 0, sizeof(int32_t) * (size_t)(nthreads + 1));
        for (t = 0; t < T->ntasks; t++) {
            const df_queue *q = &P->q[t];
            for (i = 0; i < q->nreq; i++) {
                count[q->req[i].issuer + 1]++;
            }
        }
        for (i = 0; i < nthreads; i++) {
            count[i + 1] += count[i];
        }
        for (t = 0; t < T->ntasks; t++) {
            df_queue *q = &P->q[t];
            for (i = 0; i < q->nreq; i++) {
                P->scratch_req[count[q->req[i].issuer]++] = q->req[i];
            }
            q->nreq = 0;
        }
    }
    for (i = 0; i < n; i++) {
        const df_req *r = &P->scratch_req[i];
        switch (r->kind) {
        case DF_REQ_END:
            if (nends < (int)(sizeof ends / sizeof ends[0])) {
                ends[nends].thread = r->a0;
                ends[nends].code = r->a1;
                nends++;
            } else {
                P->internal = DF_INT_QUEUE;
            }
            break;
        case DF_REQ_FORK: {
            const df_block_decl *b = &T->blocks[r->a0];
            int j;
            P->l[b->status] = 0;
            P->l[b->count] = 0;
            for (j = 0; j < b->npaths; j++) {
                start_thread(P, b->paths[j], k);
            }
            break;
        }
        case DF_REQ_START:
            start_thread(P, r->a0, k);
            break;
        case DF_REQ_ABORT:
            abort_thread(P, r->a0);
            break;
        case DF_REQ_FORWARD: {
            const df_thread_decl *src = &T->threads[r->a0];
            deliver(P, r->a1, P->l[src->err[0]], P->l[src->err[1]], P->l[src->err[2]], k, 0);
            break;
        }
        default:
            break;
        }
    }
    /* 3. ends: errors, then terminals, then plain ends; by thread within each (stable) */
    for (i = 1; i < nends; i++) {
        end_req x = ends[i];
        int j = i - 1;
        while (j >= 0 && (end_class(ends[j].code) > end_class(x.code)
                          || (end_class(ends[j].code) == end_class(x.code) && ends[j].thread > x.thread))) {
            ends[j + 1] = ends[j];
            j--;
        }
        ends[j + 1] = x;
    }
    for (i = 0; i < nends; i++) {
        int tt = ends[i].thread, j;
        int32_t code = ends[i].code;
        const df_thread_decl *th = &T->threads[tt];
        const int32_t *err = th->err;
        if (P->l[th->status] != DF_ST_RUN) {
            continue;
        }
        P->l[th->status] = DF_ST_END;
        P->l[th->wake] = DF_NEVER;
        if (code == DF_ERROR) {
            note_error(P, P->l[err[0]], P->l[err[1]], P->l[err[2]], tt);
        }
        if (th->kind == DF_THREAD_PATH) {
            const df_block_decl *b;
            if (code > 0) {
                const df_part_decl *part = &T->parts[th->part];
                if (P->l[part->result] == 0) {
                    P->l[part->result] = code;
                    for (j = 0; j < 3; j++) {
                        P->l[part->err[j]] = P->l[err[j]];
                    }
                    for (j = 0; j < part->nthreads; j++) {
                        if (part->threads[j] != tt) {
                            abort_thread(P, part->threads[j]);
                        }
                    }
                    wake(P, part->waiter, k);
                }
                continue;
            }
            b = &T->blocks[th->block];
            if (P->l[b->status] != 0) {
                continue;
            }
            if (code == DF_ERROR) {
                P->l[b->status] = 2;
                for (j = 0; j < 3; j++) {
                    P->l[b->err[j]] = P->l[err[j]];
                }
            } else {
                P->l[b->count] += 1;
                if (b->join_first || P->l[b->count] == b->npaths) {
                    P->l[b->status] = 1;
                }
            }
            if (P->l[b->status] != 0) {
                for (j = 0; j < b->npaths; j++) {
                    if (b->paths[j] != tt) {
                        abort_thread(P, b->paths[j]);
                    }
                }
                wake(P, b->owner, k);
            }
        } else if (th->kind == DF_THREAD_DEVICE) {
            for (j = 0; j < th->ndesc; j++) {
                abort_thread(P, th->desc[j]);
            }
            if (code == DF_ERROR && th->user >= 0) {
                deliver(P, th->user, P->l[err[0]], P->l[err[1]], P->l[err[2]], k, 0);
            }
            if (th->starter >= 0) {
                wake(P, th->starter, k);
            }
        } else {
            const df_part_decl *part = &T->parts[th->flow_part];
            P->l[part->result] = code;
            for (j = 0; j < 3; j++) {
                P->l[part->err[j]] = P->l[err[j]];
            }
            for (j = 0; j < th->ndesc; j++) {
                abort_thread(P, th->desc[j]);
            }
            if (th->flow_part == T->program_part) {
                P->has_end = 1;
                P->end_tick = k;
                P->end_code = code;
                if (code != 1 && P->halt == DF_NEVER) {
                    P->halt = k; /* an error no node handled: the safe stop, at step 5 */
                }
                if (code == DF_ERROR) {
                    P->has_perr = 1;
                    P->perr.site = (int32_t)P->l[err[0]];
                    P->perr.tick = P->l[err[1]];
                    P->perr.via = P->l[err[2]];
                    P->perr.thread = tt;
                }
            }
            if (th->starter >= 0) {
                wake(P, th->starter, k);
            }
        }
    }
}

/* ------------------------------------------------------------------ a tick */

void df_rt_init(df_prog *P)
{
    int t;
    P->T->init(P);
    for (t = 0; t < P->T->ntasks; t++) {
        P->q[t].nreq = P->q[t].nlog = P->q[t].nev = 0;
        if (P->T->tasks[t].dirty >= 0) {
            P->l[P->T->tasks[t].dirty] = 1;
        }
    }
    for (t = 0; t < P->T->ntargets; t++) {
        P->target_tick[t] = -DF_NEVER;
        P->target_writer[t] = -1;
    }
    P->k = 0;
    P->nerr = P->nlate = 0;
    P->has_end = P->has_perr = 0;
    P->halt = DF_NEVER;
    P->hold = 0;
    P->finished = 0;
    P->internal = 0;
    P->nev = 0;
    P->ev_overflow = 0;
    for (t = 0; t < P->T->nhal; t++) {
        P->hal_status[t] = 0;
        P->hal_u[t] = 0.0;
    }
    for (t = 0; t < P->T->ntasks; t++) {
        P->task_max_ns[t] = P->task_sum_ns[t] = P->task_n[t] = 0;
        P->task_tid[t] = 0;
    }
}

/* the program's first thread starts at the commit before tick 0 */
void df_rt_start(df_prog *P)
{
    start_thread(P, P->T->root, -1);
}

void df_rt_fault(df_prog *P, int64_t k, int binding, int status)
{
    fault(P, k, binding, status);
}

/* the commands the program starts with */
int df_rt_actuators_init(df_prog *P, df_hal *hal)
{
    return P->T->initial_commands(P, hal);
}

static int64_t now_ns(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + (int64_t)ts.tv_nsec;
}

static void run_task(df_prog *P, int t, int64_t k)
{
    if (P->task_tid[t] == 0) {
        P->task_tid[t] = df_native_thread_id(); /* once: the runner's report */
    }
    if (P->measure) {
        int64_t t0 = now_ns(), dt;
        P->T->task_fn[t](P, k);
        dt = now_ns() - t0;
        if (dt > P->task_max_ns[t]) {
            P->task_max_ns[t] = dt;
        }
        P->task_sum_ns[t] += dt;
        P->task_n[t] += 1;
    } else {
        P->T->task_fn[t](P, k);
    }
}

void df_rt_run_task(df_prog *P, int task, int64_t k)
{
    run_task(P, task, k);
}

bool df_rt_finished(const df_prog *P)
{
    return P->finished != 0;
}

void df_rt_set_hold(df_prog *P, int64_t ticks)
{
    P->hold = ticks < 0 ? 0 : ticks;
}

/* ------------------------------------------------------------------ workers */

/* A barrier that spins a little, then blocks: the two meetings of a released tick last
 * about as long as the shortest task, so a waiter that arrives first usually sees the
 * others arrive within its spin and never enters the kernel; on an overloaded machine
 * (more runnable threads than cores) it stops spinning soon and sleeps on the condition
 * instead of taking the core from the thread it waits for. */
typedef struct {
    pthread_mutex_t mu;
    pthread_cond_t cv;
    unsigned n;        /* parties */
    unsigned arrived;  /* in this round (atomic) */
    unsigned round;    /* the round number (atomic; bumped by the last to arrive) */
} df_barrier;

#define DF_SPIN 2000 /* polls before blocking */

static int barrier_init(df_barrier *B, unsigned n)
{
    B->n = n;
    B->arrived = 0;
    B->round = 0;
    if (pthread_mutex_init(&B->mu, NULL) != 0) {
        return -1;
    }
    return pthread_cond_init(&B->cv, NULL) != 0 ? -1 : 0;
}

static void barrier_destroy(df_barrier *B)
{
    (void)pthread_cond_destroy(&B->cv);
    (void)pthread_mutex_destroy(&B->mu);
}

static void barrier_wait(df_barrier *B)
{
    const unsigned round = __atomic_load_n(&B->round, __ATOMIC_ACQUIRE);
    int i;
    if (__atomic_add_fetch(&B->arrived, 1u, __ATOMIC_ACQ_REL) == B->n) {
        __atomic_store_n(&B->arrived, 0u, __ATOMIC_RELAXED);
        (void)pthread_mutex_lock(&B->mu);
        __atomic_store_n(&B->round, round + 1u, __ATOMIC_RELEASE);
        (void)pthread_cond_broadcast(&B->cv);
        (void)pthread_mutex_unlock(&B->mu);
        return;
    }
    for (i = 0; i < DF_SPIN; i++) {
        if (__atomic_load_n(&B->round, __ATOMIC_ACQUIRE) != round) {
            return;
        }
    }
    (void)pthread_mutex_lock(&B->mu);
    while (__atomic_load_n(&B->round, __ATOMIC_ACQUIRE) == round) {
        (void)pthread_cond_wait(&B->cv, &B->mu);
    }
    (void)pthread_mutex_unlock(&B->mu);
}

struct df_workers {
    df_barrier barrier;
    int n; /* workers started */
    volatile int stop;
    df_prog *P;
};

static df_workers the_workers; /* one multi-processor program per process */

long df_native_thread_id(void)
{
#if defined(__linux__)
    return (long)syscall(SYS_gettid);
#else
    return (long)getpid();
#endif
}

/* real time (df_rt_main.c): the worker of a processor runs under SCHED_FIFO at the
 * highest rate-monotonic priority of its tasks, on the CPU of its processor; without
 * permission it says so once and runs as it is */
static void worker_sched(const df_prog *P, int processor)
{
    const df_tables *T = P->T;
    struct sched_param sp;
    int rc, t, prio = 0;
    if (!P->realtime) {
        return;
    }
#if defined(__linux__)
    {
        cpu_set_t set;
        long cpus = sysconf(_SC_NPROCESSORS_ONLN);
        CPU_ZERO(&set);
        CPU_SET((size_t)(cpus > 0 ? processor % cpus : 0), &set);
        (void)pthread_setaffinity_np(pthread_self(), sizeof set, &set);
    }
#endif
    for (t = 0; t < T->ntasks; t++) {
        if (T->tasks[t].processor == processor && T->tasks[t].priority > prio) {
            prio = T->tasks[t].priority;
        }
    }
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = sched_get_priority_min(SCHED_FIFO) + prio;
    rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (rc != 0 && processor == 1) { /* once */
        (void)fprintf(stderr, "rt: no SCHED_FIFO for the workers (%s)\n", strerror(rc));
    }
}

/* is task t due at tick k (the test of the processor that runs it)? */
static int task_due(const df_prog *P, int t, int64_t k)
{
    const df_task_decl *task = &P->T->tasks[t];
    return k >= P->l[task->wake]
           && (task->period == 1 || k % task->period == task->phase % task->period);
}

/* one POSIX thread per processor 1..N-1 (never more threads than the mapping's
 * processors): between the two barriers of a tick it runs its processor's due tasks, in
 * table (priority) order; processor 0's tasks run on the calling thread, which also
 * publishes the sensors, commits and drives the actuators */
static void *worker_main(void *arg)
{
    const df_worker *me = (const df_worker *)arg;
    const int proc = me->processor;
    df_workers *W = &the_workers;
    df_prog *P = W->P;
    const df_tables *T = P->T;
    long tid = df_native_thread_id();
    int t;
    P->native_id[proc] = tid;
    for (t = 0; t < T->ntasks; t++) {
        if (T->tasks[t].processor == proc) {
            P->task_tid[t] = tid;
        }
    }
    worker_sched(P, proc);
    for (;;) {
        int64_t k;
        barrier_wait(&W->barrier);
        if (W->stop) {
            return NULL;
        }
        k = P->k;
        for (t = 0; t < T->ntasks; t++) {
            if (T->tasks[t].processor == proc && task_due(P, t, k)) {
                run_task(P, t, k);
            }
        }
        barrier_wait(&W->barrier);
    }
}

int df_workers_start(df_prog *P)
{
    df_workers *W = &the_workers;
    const df_tables *T = P->T;
    int i, t, n;
    if (T->processors <= 1) {
        return 0;
    }
    n = T->processors - 1;
    for (t = 0; t < T->ntasks; t++) {
        if (T->tasks[t].processor != 0) {
            break;
        }
    }
    if (t == T->ntasks) {
        return 0; /* every task on processor 0 */
    }
    W->P = P;
    W->stop = 0;
    W->n = 0;
    for (i = 0; i < T->processors; i++) {
        P->native_id[i] = 0;
    }
    if (barrier_init(&W->barrier, (unsigned)(n + 1)) != 0) {
        P->internal = DF_INT_THREADS;
        return -1;
    }
    P->native_id[0] = df_native_thread_id();
    for (i = 0; i < n; i++) {
        P->worker[i].processor = i + 1;
        if (pthread_create(&P->worker[i].thread, NULL, worker_main, &P->worker[i]) != 0) {
            /* the threads already started wait for a barrier that cannot fill: the run
             * stops with an internal error and the process ends with them */
            P->internal = DF_INT_THREADS;
            return -1;
        }
        W->n = i + 1;
    }
    P->workers = W;
    return 0;
}

void df_workers_stop(df_prog *P)
{
    df_workers *W = P->workers;
    int i;
    if (W == NULL) {
        return;
    }
    W->stop = 1;
    barrier_wait(&W->barrier);
    for (i = 0; i < W->n; i++) {
        (void)pthread_join(P->worker[i].thread, NULL);
    }
    barrier_destroy(&W->barrier);
    P->workers = NULL;
}

/* is a task of another processor than 0 due at tick k (the test of its worker)? */
static int others_due(const df_prog *P, int64_t k)
{
    const df_tables *T = P->T;
    int t;
    for (t = 0; t < T->ntasks; t++) {
        if (T->tasks[t].processor != 0 && task_due(P, t, k)) {
            return 1;
        }
    }
    return 0;
}

/* steps 2-3 of a multi-processor mapping: release the workers for tick k, run
 * processor 0's due tasks, wait until every worker has reacted. When no worker has its
 * task due, processor 0 goes on alone (the workers would do nothing: the same values,
 * without two barrier waits). */
void df_rt_parallel(df_prog *P, int64_t k)
{
    const df_tables *T = P->T;
    int t;
    const int others = others_due(P, k);
    P->k = k;
    if (others) {
        barrier_wait(&P->workers->barrier);
    }
    for (t = 0; t < T->ntasks; t++) {
        if (T->tasks[t].processor == 0 && k >= P->l[T->tasks[t].wake]) {
            run_task(P, t, k);
        }
    }
    if (others) {
        barrier_wait(&P->workers->barrier);
    }
}

int df_rt_tick(df_prog *P, df_hal *hal, int64_t k, int recording)
{
    int rc = P->T->tick_fn(P, hal, k, recording);
    if (rc >= 0 && k >= P->halt) {
        /* the safe stop: every actuator at zero, whatever the program still does */
        if (k == P->halt && P->T->zero_commands(P, hal) < 0) {
            return -1;
        }
        if (k >= P->halt + P->hold) {
            rc = 1;
        }
    }
    if (rc == 1) {
        P->finished = 1;
    }
    return rc;
}

/* ------------------------------------------------------------------ the outcome */

void df_rt_outcome(const df_prog *P, df_outcome *out)
{
    memset(out, 0, sizeof *out);
    out->has_end = P->has_end;
    out->end_tick = P->end_tick;
    if (P->has_end) {
        if (P->end_code == DF_ERROR && P->has_perr) {
            out->has_error = 1;
            out->error = P->perr;
            return;
        }
        if (P->end_code == 1) {
            if (P->nlate > 0) {
                out->has_error = 1;
                out->error = P->late;
                return;
            }
            out->done = 1;
            return;
        }
        out->code = "terminal";
        out->error.tick = P->end_tick;
        return;
    }
    if (P->nerr > 0) {
        out->has_error = 1;
        out->error = P->errs[0];
        return;
    }
    out->code = "timeout";
    out->error.tick = -1;
}
