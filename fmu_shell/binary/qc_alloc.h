/* The one allocator of our FMU binary's C (MODEL.so allocates through it, and hands it to
 * MODEL_python.so in QcbHost, so that memory crossing the two libraries has one owner).
 *
 * qc_malloc, qc_calloc (its product checked for overflow), qc_strdup and qc_memdup return NULL
 * when memory is short; the caller reports it and frees what it took. qc_free(NULL) does
 * nothing. qc_fail_point() is 1 where a fallible operation of the bridge (a Python C-API call)
 * must fail as if memory were short: only in test builds.
 *
 * Test builds (-DQC_ALLOC_FAIL_TEST) count every fallible operation (each allocation and each
 * qc_fail_point) and make the N-th fail: N from the environment variable QC_FAIL_AT, read once
 * when the library is loaded, or from qc_test_fail_at(N) (exported in test builds only; 0:
 * never). They also count the blocks that are allocated and not yet freed (qc_test_live), so a
 * test sees every leak of ours whatever else the process allocates.
 */
#ifndef QC_ALLOC_H
#define QC_ALLOC_H

#include <stddef.h>

void *qc_malloc(size_t size);
void *qc_calloc(size_t n, size_t size);
char *qc_strdup(const char *s);
void *qc_memdup(const void *p, size_t size);
void qc_free(void *p);
int qc_fail_point(void);

#ifdef QC_ALLOC_FAIL_TEST
#define QC_TEST_EXPORT __attribute__((visibility("default")))
/* fail the n-th fallible operation from now on (1 the next one; 0 never) */
QC_TEST_EXPORT void qc_test_fail_at(long n);
/* fallible operations since the last qc_test_fail_at (or the load) */
QC_TEST_EXPORT long qc_test_operations(void);
/* 1 once the operation qc_test_fail_at named has failed */
QC_TEST_EXPORT int qc_test_failed(void);
/* blocks qc_malloc & co. returned that are not freed yet */
QC_TEST_EXPORT long qc_test_live(void);
#endif

#endif
