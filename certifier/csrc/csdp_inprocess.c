/*
 * CSDP (libsdp.a, Debian package libsdp-dev) called in the certifier's own process.
 *
 * roaguard_csdp_solve takes an SDP in the SDPA layout (the same numbers the certifier
 * writes to a .dat-s file for the `csdp` program), builds CSDP's block matrices, solves
 * with easy_sdp (from CSDP's default start or a given one) and copies the solution back.
 * Two routines of libsdp are replaced here, which the static link allows (libsdp.a keeps
 * each in an object file of its own, and this file is linked before the archive, so the
 * archive's copies are never pulled in):
 *
 *   initparams: CSDP's own reads `param.csdp` from the working directory and prints;
 *               this one hands CSDP the parameters of the current solve, silently.
 *   user_exit:  called once per interior-point iteration; this one counts the
 *               iterations and stops the solve (CSDP returns 10) once the wall-clock
 *               deadline of the current solve has passed.
 *
 * CSDP keeps static workspaces and these parameters are process-wide, so calls must not
 * overlap: the Rust caller holds a mutex around roaguard_csdp_solve.
 */
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <csdp/declarations.h>

/* Parameters of the current solve, as set by roaguard_csdp_solve. */
static struct paramstruc current_params;
static int current_printlevel = 0;
static double current_deadline = 0.0; /* CLOCK_MONOTONIC seconds; 0: none */
static int iterations_done = 0;

/* What a solve is run with: CSDP's parameters (all of them, as the certifier chose them:
   the same values it writes to param.csdp for the `csdp` program), the print level, and the
   wall-clock limit in seconds (0: none). */
struct roaguard_csdp_settings {
  struct paramstruc params;
  int printlevel;
  double time_limit_s;
  int schur_threads;
};

/* A primal-dual point (X, y, Z) in roaguard_csdp_solve's layout (see there). */
struct roaguard_csdp_point {
  const double *x;
  const double *y;
  const double *z;
};

/* csdp_schur.c's thread count (absent when libsdp's own op_o is linked: then unused). */
extern int roaguard_csdp_schur_threads __attribute__((weak));

static double now_s(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

void initparams(struct paramstruc *params, int *pprintlevel) {
  *params = current_params;
  *pprintlevel = current_printlevel;
}

int user_exit(int n, int k, struct blockmatrix C, double *a, double dobj, double pobj,
              double constant_offset, struct constraintmatrix *constraints,
              struct blockmatrix X, double *y, struct blockmatrix Z,
              struct paramstruc params) {
  (void)n; (void)k; (void)C; (void)a; (void)dobj; (void)pobj; (void)constant_offset;
  (void)constraints; (void)X; (void)y; (void)Z; (void)params;
  iterations_done++;
  if (current_deadline > 0.0 && now_s() > current_deadline) return 1;
  return 0;
}

/* Copies a block matrix out, block after block: k*k values (column-major) of a matrix
   block, k of a diagonal block. */
static void store_blocks(const struct blockmatrix *m, double *to) {
  long at = 0;
  for (int b = 1; b <= m->nblocks; b++) {
    int k = m->blocks[b].blocksize;
    if (m->blocks[b].blockcategory == DIAG) {
      for (int i = 1; i <= k; i++) to[at++] = m->blocks[b].data.vec[i];
    } else {
      memcpy(to + at, m->blocks[b].data.mat, (size_t)k * (size_t)k * sizeof(double));
      at += (long)k * k;
    }
  }
}

/* Fills an allocated block matrix from store_blocks' layout. */
static void load_blocks(struct blockmatrix *m, const double *from) {
  long at = 0;
  for (int b = 1; b <= m->nblocks; b++) {
    int k = m->blocks[b].blocksize;
    if (m->blocks[b].blockcategory == DIAG) {
      for (int i = 1; i <= k; i++) m->blocks[b].data.vec[i] = from[at++];
    } else {
      memcpy(m->blocks[b].data.mat, from + at, (size_t)k * (size_t)k * sizeof(double));
      at += (long)k * k;
    }
  }
}

/*
 * Solves  max tr(C X)  s.t.  tr(A_i X) = rhs_i (i = 1..n_rows),  X >= 0  (block diagonal).
 *
 * block_sizes[b] (b = 0..n_blocks-1): the size of block b+1; negative for a diagonal (LP)
 * block of that length. The matrices' entries are given as parallel arrays of length
 * n_entries: matrix (0 = C, i = A_i), 1-based block, 1-based row and column with
 * row <= column (upper triangle), value. Entries must be sorted by matrix, then block,
 * then row and column, without repeats.
 *
 * x_out receives X: for each block in order, k*k values (column-major) of a matrix block
 * or k values of a diagonal block; z_out (when not NULL) receives Z in the same layout and
 * y_out (when not NULL) the n_rows dual values. iterations receives the interior-point
 * iterations.
 *
 * start (when not NULL) is the point the interior-point method starts from instead of
 * CSDP's default (initsoln): X and Z in x_out's layout, both positive definite, and y.
 * Warm starts of this kind are what the `csdp` program does with an initial solution file.
 * Returns CSDP's code (0 solved, 1 primal infeasible, 2 dual infeasible, 3 partial
 * success, 4 iteration limit, 5-9 numerical trouble, 10 stopped by user_exit), or -1
 * when the input is malformed or memory could not be had.
 */
int roaguard_csdp_solve(int n_rows, int n_blocks, const int *block_sizes, const double *rhs,
                        long n_entries, const int *mat, const int *blk, const int *row,
                        const int *col, const double *val,
                        const struct roaguard_csdp_settings *settings,
                        const struct roaguard_csdp_point *start, double *x_out,
                        double *y_out, double *z_out, double *pobj, double *dobj,
                        int *iterations) {
  struct blockmatrix C, X, Z;
  struct constraintmatrix *constraints;
  double *a, *y;
  int n = 0, b, ret;
  long e, first;

  if (n_rows < 1 || n_blocks < 1) return -1;
  for (b = 0; b < n_blocks; b++) {
    if (block_sizes[b] == 0) return -1;
    n += abs(block_sizes[b]);
  }

  /* C: every block allocated, zero, then the matrix-0 entries. */
  C.nblocks = n_blocks;
  C.blocks = calloc((size_t)n_blocks + 1, sizeof(struct blockrec));
  a = calloc((size_t)n_rows + 1, sizeof(double));
  constraints = calloc((size_t)n_rows + 1, sizeof(struct constraintmatrix));
  if (!C.blocks || !a || !constraints) return -1;
  for (b = 1; b <= n_blocks; b++) {
    int k = abs(block_sizes[b - 1]);
    C.blocks[b].blocksize = k;
    if (block_sizes[b - 1] < 0) {
      C.blocks[b].blockcategory = DIAG;
      C.blocks[b].data.vec = calloc((size_t)k + 1, sizeof(double));
    } else {
      C.blocks[b].blockcategory = MATRIX;
      C.blocks[b].data.mat = calloc((size_t)k * (size_t)k, sizeof(double));
    }
    if (!C.blocks[b].data.vec) return -1;
  }
  for (e = 0; e < n_rows; e++) a[e + 1] = rhs[e];

  /* Walk the sorted entries: matrix 0 fills C, the others become sparse blocks, one per
     (constraint, block), linked in increasing block order. */
  e = 0;
  while (e < n_entries) {
    int m = mat[e], bb = blk[e];
    if (m < 0 || m > n_rows || bb < 1 || bb > n_blocks) return -1;
    int k = abs(block_sizes[bb - 1]);
    first = e;
    while (e < n_entries && mat[e] == m && blk[e] == bb) {
      if (row[e] < 1 || col[e] < row[e] || col[e] > k) return -1;
      if (block_sizes[bb - 1] < 0 && row[e] != col[e]) return -1;
      e++;
    }
    if (m == 0) {
      for (long q = first; q < e; q++) {
        int i = row[q], j = col[q];
        if (block_sizes[bb - 1] < 0) {
          C.blocks[bb].data.vec[i] = val[q];
        } else {
          C.blocks[bb].data.mat[ijtok(i, j, k)] = val[q];
          C.blocks[bb].data.mat[ijtok(j, i, k)] = val[q];
        }
      }
      continue;
    }
    struct sparseblock *s = calloc(1, sizeof(struct sparseblock));
    if (!s) return -1;
    int cnt = (int)(e - first);
    s->numentries = cnt;
    s->blocknum = bb;
    s->blocksize = k;
    s->constraintnum = m;
    s->entries = malloc(((size_t)cnt + 1) * sizeof(double));
    s->iindices = malloc(((size_t)cnt + 1) * sizeof(int));
    s->jindices = malloc(((size_t)cnt + 1) * sizeof(int));
    if (!s->entries || !s->iindices || !s->jindices) return -1;
    for (int q = 0; q < cnt; q++) {
      s->entries[q + 1] = val[first + q];
      s->iindices[q + 1] = row[first + q];
      s->jindices[q + 1] = col[first + q];
    }
    /* Append at the end of constraint m's list (entries arrive in block order). */
    if (!constraints[m].blocks) {
      constraints[m].blocks = s;
    } else {
      struct sparseblock *last = constraints[m].blocks;
      while (last->next) last = last->next;
      last->next = s;
    }
  }

  current_params = settings->params;
  current_printlevel = settings->printlevel;
  current_deadline = settings->time_limit_s > 0.0 ? now_s() + settings->time_limit_s : 0.0;
  iterations_done = 0;
  if (&roaguard_csdp_schur_threads) roaguard_csdp_schur_threads = settings->schur_threads;

  initsoln(n, n_rows, C, a, constraints, &X, &y, &Z);
  if (start) {
    load_blocks(&X, start->x);
    load_blocks(&Z, start->z);
    for (e = 0; e < n_rows; e++) y[e + 1] = start->y[e];
  }
  ret = easy_sdp(n, n_rows, C, a, constraints, 0.0, &X, &y, &Z, pobj, dobj);
  *iterations = iterations_done;

  store_blocks(&X, x_out);
  if (z_out) store_blocks(&Z, z_out);
  if (y_out)
    for (e = 0; e < n_rows; e++) y_out[e] = y[e + 1];
  free_prob(n, n_rows, C, a, constraints, X, y, Z);
  current_deadline = 0.0;
  return ret;
}
