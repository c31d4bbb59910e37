/* The one allocator of our FMU binary (qc_alloc.h). */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "qc_alloc.h"

#ifdef QC_ALLOC_FAIL_TEST
static long fail_at;    /* the operation to fail, counted from the last reset; 0: never */
static long operations; /* fallible operations since the last reset */
static int failed;
static long live;

__attribute__((constructor)) static void read_fail_at(void) {
    const char *v = getenv("QC_FAIL_AT");
    if (v && *v) __atomic_store_n(&fail_at, strtol(v, NULL, 10), __ATOMIC_SEQ_CST);
}

void qc_test_fail_at(long n) {
    __atomic_store_n(&operations, 0, __ATOMIC_SEQ_CST);
    __atomic_store_n(&failed, 0, __ATOMIC_SEQ_CST);
    __atomic_store_n(&fail_at, n, __ATOMIC_SEQ_CST);
}

long qc_test_operations(void) { return __atomic_load_n(&operations, __ATOMIC_SEQ_CST); }
int qc_test_failed(void) { return __atomic_load_n(&failed, __ATOMIC_SEQ_CST); }
long qc_test_live(void) { return __atomic_load_n(&live, __ATOMIC_SEQ_CST); }

int qc_fail_point(void) {
    long k = __atomic_add_fetch(&operations, 1, __ATOMIC_SEQ_CST);
    if (k != __atomic_load_n(&fail_at, __ATOMIC_SEQ_CST)) return 0;
    __atomic_store_n(&failed, 1, __ATOMIC_SEQ_CST);
    return 1;
}

static void *counted(void *p) {
    if (p) __atomic_add_fetch(&live, 1, __ATOMIC_SEQ_CST);
    return p;
}
#define FAIL_POINT() qc_fail_point()
#else
int qc_fail_point(void) { return 0; }
#define counted(p) (p)
#define FAIL_POINT() 0
#endif

void *qc_malloc(size_t size) {
    if (FAIL_POINT()) return NULL;
    return counted(malloc(size ? size : 1));
}

void *qc_calloc(size_t n, size_t size) {
    if (FAIL_POINT()) return NULL;
    if (size && n > SIZE_MAX / size) return NULL;
    return counted(calloc(n ? n : 1, size ? size : 1));
}

void *qc_memdup(const void *p, size_t size) {
    void *out = qc_malloc(size);
    if (out && size) memcpy(out, p, size);
    return out;
}

char *qc_strdup(const char *s) { return qc_memdup(s, strlen(s) + 1); }

void qc_free(void *p) {
    if (!p) return;
#ifdef QC_ALLOC_FAIL_TEST
    __atomic_sub_fetch(&live, 1, __ATOMIC_SEQ_CST);
#endif
    free(p);
}
