/* df_json.h - the outcome of a run as one JSON object on stdout (the runners' last line). */
#ifndef DF_JSON_H
#define DF_JSON_H

#include <stdio.h>

#include "dualflow_rt.h"

/* a JSON string: quotes, backslashes and control characters escaped */
void df_json_string(FILE *f, const char *s);
/* {"event": ..., "error": ..., "ticks": n, ...: the fields every runner prints, then
 * `extra` (already JSON, starting with a comma, or "") and the closing brace */
/* asked: the run was limited by the caller's --ticks; a run that reaches that limit without
 * ending is "stopped", not the "timeout" error of a scenario whose time ran out. */
void df_json_outcome(FILE *f, const df_prog *P, long ticks, int asked, double sim_s,
                     const char *extra);
void df_json_number(FILE *f, double v);

#endif
