/*
 * The Schur complement of CSDP's interior-point step, O_ij = tr(A_i Zi A_j X), replacing
 * libsdp's op_o at static-link time (libsdp.a keeps op_o in an object file of its own;
 * this file is linked before the archive, as csdp_inprocess.c's initparams is).
 *
 * Why: the constraint matrices of an SOS program are the coefficient-matching rows of
 * Gram matrices. In a block of size n they have few entries each (the pairs of basis
 * monomials whose product is the row's monomial) but together cover the whole block.
 * libsdp's op_o sums over every pair of entries of A_i and A_j, reading Zi and X at
 * scattered places, about (n^2/2)^2 operations a step with little reuse. Here, for each
 * constraint j in a matrix block, Y = Zi A_j X is formed densely, as Zi[:, R] * (X[:, S])'
 * for A_j's entries (r, s) in R and S, and Y + Y' with it: one dsyr2k of inner dimension
 * 2 nnz(A_j), upper triangle. Then O_ij += tr(A_i Y) for every constraint i in the block
 * reads Y + Y' at A_i's (upper-triangle) entries. The same 2 n^4 flops for a
 * dense-covering block, but in BLAS-3 order. The columns j of a block are independent, so
 * they are dealt to roaguard_csdp_schur_threads threads (deterministically: each entry is
 * summed by one thread in a fixed order).
 *
 * Conventions (csdp/blockmat.h, index.h): blocks are 1-based; MATRIX blocks are n x n
 * column-major (ijtok); DIAG blocks are vectors with indices 1..n; a constraint block's
 * entries are 1-based (i, j) with i <= j, an entry i < j standing for both (i, j) and
 * (j, i); O is k x k column-major, 1-based through ijtok, with the leading dimension CSDP
 * gives it (k + 1 when k is even, else k), and is filled whole (symmetric).
 */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <csdp/declarations.h>

void dsyr2k_(const char *uplo, const char *trans, const int *n, const int *k,
             const double *alpha, const double *a, const int *lda, const double *b,
             const int *ldb, const double *beta, double *c, const int *ldc);

/* Threads that share one matrix block's Schur columns (set by csdp_inprocess.c before each
   solve; 1 when the caller runs other solves at the same time). Every entry O_ij is
   computed by one thread in the same order whatever the count, so the answer does not
   depend on it. */
#define MAX_SCHUR_THREADS 16
int roaguard_csdp_schur_threads = 1;

/* Blocks smaller than this run on one thread whatever the count: their columns take about
   a millisecond an interior-point iteration, less than starting threads costs when the
   other cores are busy (measured: the gtm-sp-cubic sextic, blocks of 20 and less, took 8x
   longer in its solves with 2 threads than with 1 while another job used both cores). */
#define MIN_THREADED_BLOCK 64

/* Workspace kept between calls (op_o runs once per interior-point iteration): grown as
   needed, never freed before exit. One per copy of this file (the second in-process CSDP
   compiles it again under other names), and each copy is used under its own lock. The
   dense products Y and the factors L, R are per thread. */
struct column_work {
  double *y, *l;
  size_t cap_y, cap_l;
};
static struct column_work column_work[MAX_SCHUR_THREADS];
static double *work_d = NULL, *work_w = NULL;
static size_t cap_d = 0, cap_w = 0, cap_pos = 0, cap_off = 0;
/* A block's constraint entries flattened for the reductions tr(A_i Y): position in the
   column-major block and weight (halved on the diagonal, as S = Y + Y' is read), and each
   constraint's range. Shared read-only by the threads. */
static int *work_pos = NULL, *work_off = NULL;
/* The constraint blocks of each block, in increasing constraint order: lists[starts[b]]
   to lists[starts[b + 1] - 1]. */
static struct sparseblock **lists = NULL;
static int *starts = NULL;
static size_t cap_lists = 0, cap_starts = 0;

/* Grows the workspace *p to `want` elements of `size` bytes; 0 when memory is short. */
static int grow_ptrs(void **p, size_t *cap, size_t want, size_t size) {
  if (want <= *cap) return 1;
  void *q = realloc(*p, want * size);
  if (!q) return 0;
  *p = q;
  *cap = want;
  return 1;
}

static int grow(double **p, size_t *cap, size_t want) {
  return grow_ptrs((void **)p, cap, want, sizeof(double));
}

/* The columns jj = first, first + stride, ... of one MATRIX block (see matrix_block), with
   the workspace `w`. Column j of O (rows i <= j) is written by this call only. */
struct block_columns {
  int ldo, count, n, first, stride, ok;
  struct sparseblock **list;
  const double *zi, *x;
  double *o;
  struct column_work *w;
};

static void block_columns(struct block_columns *c) {
  const int n = c->n;
  for (int jj = c->first; jj < c->count; jj += c->stride) {
    struct sparseblock *aj = c->list[jj];
    int t = 0;
    for (int l = 1; l <= aj->numentries; l++) t += aj->iindices[l] == aj->jindices[l] ? 1 : 2;
    if (t == 0) continue;
    if (!grow(&c->w->l, &c->w->cap_l, 2 * (size_t)n * (size_t)t)) {
      c->ok = 0;
      return;
    }
    double *lm = c->w->l, *rm = c->w->l + (size_t)n * (size_t)t;
    /* Columns of L: Zi[:, r]; columns of R: v X[:, s], for each (r, s) standing in A_j. */
    int col = 0;
    for (int l = 1; l <= aj->numentries; l++) {
      int r = aj->iindices[l], s = aj->jindices[l];
      double v = aj->entries[l];
      for (int pass = 0; pass < (r == s ? 1 : 2); pass++) {
        int rr = pass ? s : r, ss = pass ? r : s;
        memcpy(lm + (size_t)col * n, c->zi + ijtok(1, rr, n), (size_t)n * sizeof(double));
        const double *restrict xs = c->x + ijtok(1, ss, n);
        double *restrict rc = rm + (size_t)col * n;
        for (int q = 0; q < n; q++) rc[q] = v * xs[q];
        col++;
      }
    }
    /* S = L R' + R L' = Y + Y' with Y = Zi A_j X (X symmetric, so R' has the rows
       v X[s, :]), upper triangle only, in one rank-2t update (tr(A_i Y) reads S at A_i's
       upper-triangle entries). */
    const double one = 1.0, zero = 0.0;
    double *y = c->w->y;
    dsyr2k_("U", "N", &n, &t, &one, lm, &n, rm, &n, &zero, y, &n);
    int j = aj->constraintnum;
    double *oj = c->o + ijtok(1, j, c->ldo);
    for (int ii = 0; ii <= jj; ii++) {
      double sum = 0.0;
      for (int f = work_off[ii]; f < work_off[ii + 1]; f++) sum += work_w[f] * y[work_pos[f]];
      oj[c->list[ii]->constraintnum - 1] += sum;
    }
  }
}

static void *block_columns_thread(void *c) {
  block_columns(c);
  return NULL;
}

/* One MATRIX block b: adds tr(A_i Zi A_j X) over the block to O for every pair of
   constraints with entries in it (`list`: the block's constraint blocks in increasing
   constraint order, `count` of them). The columns are dealt round-robin to
   roaguard_csdp_schur_threads threads (a thread that cannot be started has its share
   done here). Returns 0 when memory could not be had. */
static int matrix_block(int ldo, struct sparseblock **list, int count, const double *zi,
                        const double *x, int n, double *o) {
  size_t entries = 0;
  for (int jj = 0; jj < count; jj++) entries += (size_t)list[jj]->numentries;
  int threads = roaguard_csdp_schur_threads;
  if (threads > MAX_SCHUR_THREADS) threads = MAX_SCHUR_THREADS;
  if (threads > count) threads = count;
  if (threads < 1 || n < MIN_THREADED_BLOCK) threads = 1;
  for (int k = 0; k < threads; k++)
    if (!grow(&column_work[k].y, &column_work[k].cap_y, (size_t)n * (size_t)n)) return 0;
  if (!grow(&work_w, &cap_w, entries + 1) ||
      !grow_ptrs((void **)&work_pos, &cap_pos, entries + 1, sizeof(int)) ||
      !grow_ptrs((void **)&work_off, &cap_off, (size_t)count + 1, sizeof(int)))
    return 0;
  size_t e = 0;
  for (int jj = 0; jj < count; jj++) {
    struct sparseblock *a = list[jj];
    work_off[jj] = (int)e;
    for (int l = 1; l <= a->numentries; l++, e++) {
      int p = a->iindices[l], q = a->jindices[l];
      work_pos[e] = (int)ijtok(p, q, n);
      work_w[e] = p == q ? 0.5 * a->entries[l] : a->entries[l];
    }
  }
  work_off[count] = (int)e;
  struct block_columns share[MAX_SCHUR_THREADS];
  pthread_t thread[MAX_SCHUR_THREADS];
  int started[MAX_SCHUR_THREADS];
  for (int k = 0; k < threads; k++) {
    share[k] = (struct block_columns){.ldo = ldo, .count = count, .n = n, .first = k,
                                      .stride = threads, .ok = 1, .list = list, .zi = zi,
                                      .x = x, .o = o, .w = &column_work[k]};
    started[k] = k > 0 && pthread_create(&thread[k], NULL, block_columns_thread, &share[k]) == 0;
  }
  block_columns(&share[0]);
  int ok = share[0].ok;
  for (int k = 1; k < threads; k++) {
    if (started[k])
      pthread_join(thread[k], NULL);
    else
      block_columns(&share[k]);
    ok = ok && share[k].ok;
  }
  return ok;
}

/* One DIAG block: tr(A_i Zi A_j X) = sum_l a_i[l] a_j[l] zi[l] x[l]. */
static int diag_block(int ldo, struct sparseblock **list, int count, const double *zi,
                      const double *x, int n, double *o) {
  if (!grow(&work_d, &cap_d, (size_t)n + 1)) return 0;
  double *w = work_d;
  for (int l = 0; l <= n; l++) w[l] = 0.0;
  for (int jj = 0; jj < count; jj++) {
    struct sparseblock *aj = list[jj];
    for (int l = 1; l <= aj->numentries; l++) {
      int p = aj->iindices[l];
      w[p] = aj->entries[l] * zi[p] * x[p];
    }
    int j = aj->constraintnum;
    for (int ii = 0; ii <= jj; ii++) {
      struct sparseblock *ai = list[ii];
      double s = 0.0;
      for (int l = 1; l <= ai->numentries; l++) s += ai->entries[l] * w[ai->iindices[l]];
      o[ijtok(ai->constraintnum, j, ldo)] += s;
    }
    for (int l = 1; l <= aj->numentries; l++) w[aj->iindices[l]] = 0.0;
  }
  return 1;
}

void op_o(int k, struct constraintmatrix *constraints, struct sparseblock **byblocks,
          struct blockmatrix Zi, struct blockmatrix X, double *O, struct blockmatrix work1,
          struct blockmatrix work2) {
  (void)byblocks; (void)work1; (void)work2;
  int nb = X.nblocks, ok = 1;
  /* CSDP's leading dimension of O: k + 1 for an even k (sdp.c pads it to odd). */
  int ldo = k % 2 == 0 ? k + 1 : k;
  memset(O, 0, (size_t)ldo * (size_t)k * sizeof(double));
  /* Group the constraint blocks by block (counting sort on the block number; constraints
     in increasing order within each block). */
  size_t total = 0;
  for (int i = 1; i <= k; i++)
    for (struct sparseblock *a = constraints[i].blocks; a; a = a->next) total++;
  if (!grow_ptrs((void **)&starts, &cap_starts, (size_t)nb + 2, sizeof(int)) ||
      !grow_ptrs((void **)&lists, &cap_lists, total + 1, sizeof(struct sparseblock *))) {
    O[0] = NAN;
    return;
  }
  for (int b = 0; b <= nb + 1; b++) starts[b] = 0;
  for (int i = 1; i <= k; i++)
    for (struct sparseblock *a = constraints[i].blocks; a; a = a->next) starts[a->blocknum + 1]++;
  for (int b = 1; b <= nb + 1; b++) starts[b] += starts[b - 1];
  for (int i = 1; i <= k; i++)
    for (struct sparseblock *a = constraints[i].blocks; a; a = a->next) lists[starts[a->blocknum]++] = a;
  /* starts[b] now holds the end of block b; shift back to beginnings. */
  for (int b = nb + 1; b >= 1; b--) starts[b] = starts[b - 1];
  starts[0] = 0;
  for (int b = 1; b <= nb && ok; b++) {
    int n = X.blocks[b].blocksize;
    struct sparseblock **list = lists + starts[b];
    int count = starts[b + 1] - starts[b];
    switch (X.blocks[b].blockcategory) {
    case MATRIX:
      ok = matrix_block(ldo, list, count, Zi.blocks[b].data.mat, X.blocks[b].data.mat, n, O);
      break;
    case DIAG:
      ok = diag_block(ldo, list, count, Zi.blocks[b].data.vec, X.blocks[b].data.vec, n, O);
      break;
    default:
      ok = 0; /* CSDP keeps Zi and X unpacked; a packed block is not expected here. */
      break;
    }
  }
  if (!ok) {
    /* Out of memory (or an unexpected block): CSDP itself exits in this case; a NaN in O
       makes its Cholesky factorisation fail instead, and the solve is reported as
       numerical trouble. */
    O[0] = NAN;
    return;
  }
  /* The lower triangle from the upper. */
  for (int j = 1; j <= k; j++) {
    for (int i = j + 1; i <= k; i++) O[ijtok(i, j, ldo)] = O[ijtok(j, i, ldo)];
  }
}
