/* Batched evaluation of one generated function (hand-written runtime, not generated).
 *
 * sbr_batch_eval calls a generated function <prefix>_<name>(arg, res, iw, w, mem) at n
 * points: for point k, argument i is read from arg[i] + k * arg_stride[i] and result j
 * is written to res[j] + k * res_stride[j] (strides in doubles; a stride of 0 broadcasts
 * one value to every point). Above SBR_BATCH_MIN_POINTS points per thread the range is
 * split into contiguous chunks over POSIX threads; the generated functions use no work
 * memory (SZ_IW = SZ_W = 0 in every generated header), so concurrent calls are safe.
 * Used by sbr_codegen/runtime/compiled.py.
 */
#include <pthread.h>
#include <stddef.h>

/* The signature of every generated function (casadi_int is long long in the headers). */
typedef int (*sbr_fn)(const double **arg, double **res, long long *iw, double *w, int mem);

enum {
  SBR_BATCH_MAX_IO = 16,        /* most arguments (and results) of a generated function */
  SBR_BATCH_MAX_THREADS = 64,
  SBR_BATCH_MIN_POINTS = 2048   /* fewer points per thread than this: one thread */
};

typedef struct {
  sbr_fn fn;
  int n_arg, n_res;
  const double *const *arg;
  const long long *arg_stride;
  double *const *res;
  const long long *res_stride;
  long long begin, end;
  int failed;                   /* 1 if any call returned non-zero */
} batch_chunk;

static void *eval_chunk(void *p) {
  batch_chunk *c = p;
  const double *a[SBR_BATCH_MAX_IO];
  double *r[SBR_BATCH_MAX_IO];
  for (long long k = c->begin; k < c->end; ++k) {
    for (int i = 0; i < c->n_arg; ++i) a[i] = c->arg[i] + k * c->arg_stride[i];
    for (int j = 0; j < c->n_res; ++j) r[j] = c->res[j] + k * c->res_stride[j];
    if (c->fn(a, r, NULL, NULL, 0) != 0) c->failed = 1;
  }
  return NULL;
}

/* Evaluate fn at n points on at most n_threads threads. Returns 0 on success, 1 if a
 * call failed, 2 if the arguments are out of range, 3 if a thread could not start. */
int sbr_batch_eval(void *fn, int n_arg, const double *const *arg, const long long *arg_stride,
                   int n_res, double *const *res, const long long *res_stride, long long n,
                   int n_threads) {
  if (!fn || n_arg < 0 || n_arg > SBR_BATCH_MAX_IO || n_res < 1 || n_res > SBR_BATCH_MAX_IO ||
      n < 0)
    return 2;
  long long most = n / SBR_BATCH_MIN_POINTS;
  if (n_threads > most) n_threads = (int)most;
  if (n_threads > SBR_BATCH_MAX_THREADS) n_threads = SBR_BATCH_MAX_THREADS;
  if (n_threads < 1) n_threads = 1;
  batch_chunk chunks[SBR_BATCH_MAX_THREADS];
  pthread_t threads[SBR_BATCH_MAX_THREADS];
  int started = 1, status = 0;
  for (int t = 0; t < n_threads; ++t)
    chunks[t] = (batch_chunk){(sbr_fn)fn, n_arg, n_res, arg, arg_stride, res, res_stride,
                              n * t / n_threads, n * (t + 1) / n_threads, 0};
  for (int t = 1; t < n_threads; ++t, ++started)
    if (pthread_create(&threads[t], NULL, eval_chunk, &chunks[t]) != 0) {
      status = 3;
      break;
    }
  eval_chunk(&chunks[0]);
  for (int t = 1; t < started; ++t) pthread_join(threads[t], NULL);
  for (int t = 0; t < n_threads && !status; ++t)
    if (chunks[t].failed) status = 1;
  return status;
}
