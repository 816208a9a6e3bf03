/* df_sim_main.c - the simulation runner as a program of its own (no Python needed):
 *
 *     ./sim PLANT.param_file [--ticks N] [--hold TICKS] [--trace TRACE.csv]
 *
 * --hold: the ticks of the safe stop after an unhandled error (default: 0.5 s)
 *
 * runs the program against the C plant, the whole loop in C, and prints the outcome as
 * one JSON object. --trace writes one row per tick (the program's channels, then the
 * plant's), with a header of channel names. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "df_json.h"
#include "df_plant.h"
#include "df_sim.h"
#include "program.h"

#define CHUNK 1000

static double rows[CHUNK * (DF_NTRACE + DFP_NCHANNELS)];
static int64_t ev_tick[CHUNK * 8];
static int32_t ev_site[CHUNK * 8];

int main(int argc, char **argv)
{
    const char *param_file = NULL, *trace = NULL;
    long ticks = -1, hold = -1, done = 0;
    int i, asked, ncols = df_sim_columns();
    char err[256];
    char extra[512];
    double fin[8];
    FILE *tf = NULL;
    for (i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--ticks") == 0 && i + 1 < argc) {
            ticks = strtol(argv[++i], NULL, 10);
        } else if (strcmp(argv[i], "--hold") == 0 && i + 1 < argc) {
            hold = strtol(argv[++i], NULL, 10);
        } else if (strcmp(argv[i], "--trace") == 0 && i + 1 < argc) {
            trace = argv[++i];
        } else if (param_file == NULL) {
            param_file = argv[i];
        } else {
            param_file = NULL;
            break;
        }
    }
    if (param_file == NULL) {
        (void)fprintf(stderr, "usage: %s PLANT.param_file [--ticks N] [--hold TICKS] [--trace TRACE.csv]\n", argv[0]);
        return 2;
    }
    if (df_sim_open(param_file, err, (int)sizeof err) != 0) {
        (void)fprintf(stderr, "%s\n", err);
        return 1;
    }
    if (hold >= 0) {
        df_sim_set_hold(hold);
    }
    asked = ticks >= 0;
    if (ticks < 0) {
        ticks = df_sim_default_ticks();
    }
    if (trace != NULL) {
        tf = fopen(trace, "w");
        if (tf == NULL) {
            (void)fprintf(stderr, "cannot write %s\n", trace);
            return 1;
        }
        (void)fputs("tick", tf);
        for (i = 0; i < ncols; i++) {
            (void)fprintf(tf, ",%s", df_sim_column_name(i));
        }
        (void)fputc('\n', tf);
    }
    while (done < ticks) {
        long want = ticks - done < CHUNK ? ticks - done : CHUNK;
        long got = df_sim_run(want, tf != NULL ? rows : NULL, ev_tick, ev_site, CHUNK * 8);
        long r;
        if (got < 0) {
            break;
        }
        for (r = 0; tf != NULL && r < got; r++) {
            (void)fprintf(tf, "%ld", done + r);
            for (i = 0; i < ncols; i++) {
                (void)fprintf(tf, ",%.17g", rows[r * ncols + i]);
            }
            (void)fputc('\n', tf);
        }
        done += got;
        if (got < want) {
            break;
        }
    }
    if (tf != NULL) {
        (void)fclose(tf);
    }
    df_sim_final(fin);
    if (fin[0] != 0.0) {
        (void)snprintf(extra, sizeof extra,
                       ", \"object\": {\"x\": %.17g, \"y\": %.17g}, \"fingers\": %.17g, "
                       "\"actuators\": [%.17g, %.17g, %.17g], \"max_push\": %.17g",
                       fin[1], fin[2], fin[3], fin[4], fin[5], fin[6], fin[7]);
    } else {
        (void)snprintf(extra, sizeof extra,
                       ", \"object\": null, \"fingers\": %.17g, "
                       "\"actuators\": [%.17g, %.17g, %.17g], \"max_push\": %.17g",
                       fin[3], fin[4], fin[5], fin[6], fin[7]);
    }
    df_json_outcome(stdout, df_sim_prog(), done, asked, df_sim_loop_seconds(), extra);
    return df_sim_internal() ? 3 : 0;
}
