/* df_json.c - see df_json.h */
#include "df_json.h"

#include <math.h>
#include <string.h>

void df_json_string(FILE *f, const char *s)
{
    const unsigned char *p = (const unsigned char *)s;
    (void)fputc('"', f);
    for (; *p; p++) {
        if (*p == '"' || *p == '\\') {
            (void)fprintf(f, "\\%c", *p);
        } else if (*p < 0x20 || *p == 0x7f) {
            (void)fprintf(f, "\\u%04x", (unsigned)*p);
        } else {
            (void)fputc(*p, f);
        }
    }
    (void)fputc('"', f);
}

void df_json_number(FILE *f, double v)
{
    if (isfinite(v)) {
        (void)fprintf(f, "%.17g", v);
    } else {
        (void)fputs("null", f);
    }
}

void df_json_outcome(FILE *f, const df_prog *P, long ticks, int asked, double sim_s,
                     const char *extra)
{
    df_outcome o;
    const df_tables *T = P->T;
    int stopped;
    df_rt_outcome(P, &o);
    /* the caller's own tick limit cut the run short: not an error of the program */
    stopped = asked && !o.done && !o.has_error && o.code != NULL && strcmp(o.code, "timeout") == 0;
    (void)fputs("{\"event\": ", f);
    df_json_string(f, o.done ? "done" : stopped ? "stopped" : "error");
    (void)fputs(", \"error\": ", f);
    if (o.done || stopped) {
        (void)fputs("null", f);
    } else if (o.has_error && o.error.site >= 0 && o.error.site < T->nerrors) {
        (void)fputs("{\"code\": ", f);
        df_json_string(f, T->errors[o.error.site].code);
        (void)fputs(", \"element\": ", f);
        df_json_string(f, T->errors[o.error.site].element);
        (void)fprintf(f, ", \"tick\": %lld}", (long long)o.error.tick);
    } else {
        (void)fputs("{\"code\": ", f);
        df_json_string(f, o.code != NULL ? o.code : "internal");
        (void)fputs(", \"element\": ", f);
        df_json_string(f, T->name);
        if (o.error.tick >= 0) {
            (void)fprintf(f, ", \"tick\": %lld}", (long long)o.error.tick);
        } else {
            (void)fputs(", \"tick\": null}", f);
        }
    }
    (void)fprintf(f, ", \"ticks\": %ld, \"sim_s\": ", ticks);
    df_json_number(f, sim_s);
    (void)fputs(", \"program\": ", f);
    df_json_string(f, T->name);
    (void)fputs(", \"mapping\": ", f);
    df_json_string(f, T->mapping);
    if (P->halt != DF_NEVER && P->halt < (int64_t)ticks) { /* docs/runtime.md, "The safe stop" */
        long held = ticks - 1 - (long)P->halt;
        (void)fprintf(f, ", \"safe_stop\": {\"tick\": %lld, \"hold_ticks\": %ld, \"hold\": ",
                      (long long)P->halt, held);
        df_json_number(f, (double)held * T->tick);
        (void)fputs("}", f);
    }
    if (P->internal) {
        (void)fprintf(f, ", \"internal\": %d", P->internal);
    }
    (void)fputs(extra, f);
    (void)fputs("}\n", f);
}
