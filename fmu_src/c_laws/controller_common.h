/* What the C controllers share besides the nominal model: their messages in
 * the form the Python twins print them (so that both twins refuse with the
 * same words), and the refusal of a step that the pythonfmu twins make in
 * heli_fmu_common.ControllerCore. */
#ifndef CONTROLLER_COMMON_H
#define CONTROLLER_COMMON_H

#include <stddef.h>

#if defined(__GNUC__)
#define CONTROLLER_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define CONTROLLER_PRINTF(f, a)
#endif

/* Python's repr() of a float ("4.07", "1e-12", "-1.0", "nan", "inf") into
 * buf (at least 32 bytes); returns buf. */
char *py_repr(double x, char *buf);

/* A growing "; "-separated list of problems in a fixed buffer: what the Python
 * twins build with "; ".join(problems).  Never writes past len; a list that
 * does not fit ends in "...". */
typedef struct {
    char *text;
    size_t len;
    size_t used;
    int count;
} ProblemList;

void problems_init(ProblemList *p, char *buf, size_t len);
/* Appends one problem (printf format). */
void problems_add(ProblemList *p, const char *fmt, ...) CONTROLLER_PRINTF(2, 3);

#define CONTROLLER_MAX_INPUT 1e6 /* the ten inputs' Euclidean norm beyond this is refused: no rig measures it */
#define CONTROLLER_MAX_STEP 1.0  /* [s] longest communication step: a sampled-data controller */

/* Why a step from ``time`` over h [s] with the ten inputs ``in`` (named
 * ``names``) is refused, into msg, returning 1; or 0. */
int controller_step_refusal(const double in[10], const char *const names[10], double time, double h, char *msg,
                            size_t len);

#endif
