/* The test driver of a generated C controller (tests/c_driver/mod.rs): one subsystem, chosen at
 * compile time (HAC_HEADER, HAC_STEM = prefix_sub_, HAC_UPSTEM = PREFIX_SUB_), driven over stdin
 * one command per line, one reply line each, numbers as %.17g (they round-trip an f64):
 *   a 0|1  set_adaptation        o 0|1  set_outer_loop      b 0|1  set_robust
 *   l k    set_limiter (status)  x      reset               q      quit
 *   s v... step: y_p (L), z_p (NE), y_g (PG), command (NC); reply: status, error input and
 *          index, the outputs when the step was taken, then z, Theta and u_prev
 *   n      step with y_p = NULL (status)
 * HAC_REAL is the controller's scalar (double, or float for the f32 variant). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include HAC_HEADER

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define F(x) CAT(HAC_STEM, x)
#define K(x) CAT(HAC_UPSTEM, x)
#define NIN (K(L) + K(NE) + K(PG) + K(NC))
#ifndef HAC_REAL
#define HAC_REAL double
#endif

static void put(double x)
{
    if (isnan(x)) {
        fputs(" nan", stdout);
    } else if (isinf(x)) {
        fputs(x > 0 ? " inf" : " -inf", stdout);
    } else {
        printf(" %.17g", x);
    }
}

static void put_all(const HAC_REAL *v, int n)
{
    for (int i = 0; i < n; ++i) {
        put(v[i]);
    }
}

int main(void)
{
    F(controller) c;
    F(output) o;
    static char line[1 << 16];
    HAC_REAL in[NIN + 1];
    F(init)(&c);
    printf("sizes %d %d %d %d %d %d %d %d %d %d\n", K(L), K(NE), K(PG), K(NC), K(M), K(NF), K(P),
           K(NS), K(N), K(LIMITERS));
    fflush(stdout);
    while (fgets(line, sizeof line, stdin)) {
        char *p = line + 1;
        switch (line[0]) {
        case 'a':
            F(set_adaptation)(&c, atoi(p));
            puts("ok");
            break;
        case 'o':
            F(set_outer_loop)(&c, atoi(p));
            puts("ok");
            break;
        case 'b':
            F(set_robust)(&c, atoi(p));
            puts("ok");
            break;
        case 'l':
            printf("%d\n", F(set_limiter)(&c, atoi(p)));
            break;
        case 'x':
            F(reset)(&c);
            puts("ok");
            break;
        case 'n':
            printf("%d\n", F(step)(&c, NULL, in, in, in, &o));
            break;
        case 's': {
            int st;
            for (int i = 0; i < NIN; ++i) {
                in[i] = (HAC_REAL)strtod(p, &p);
            }
            o.error_input = -2;
            o.error_index = -2;
            st = F(step)(&c, in, in + K(L), in + K(L) + K(NE), in + K(L) + K(NE) + K(PG), &o);
            printf("%d %d %d", st, o.error_input, o.error_index);
            if (st == 0) {
                put_all(o.u, K(M));
                put_all(o.u_cmd, K(M));
                put_all(o.r, K(NE));
                put_all(o.z_p_cmd, K(NE));
                printf(" %d", o.has_z_g_cmd);
                put_all(o.z_g_cmd, K(NF));
                put(o.gamma);
                put_all(o.e_y, K(P));
            }
            put_all(c.z, K(NS));
            put_all(c.theta, K(N) * K(M));
            put_all(c.u_prev, K(M));
            putchar('\n');
            break;
        }
        case 'q':
            return 0;
        default:
            puts("?");
        }
        fflush(stdout);
    }
    return 0;
}
