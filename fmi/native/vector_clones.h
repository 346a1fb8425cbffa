/* VECTOR_CLONES before a function: compiled twice, for x86-64 CPUs with AVX2 and for any
 * x86-64 CPU, and the dynamic loader picks the running CPU's (target_clones, GCC and
 * clang on glibc). `flatten` inlines the function's callees into each clone, so that they
 * are vectorised with it. AVX2 without FMA does the same IEEE operations four at a time,
 * and the compiler neither contracts nor reassociates them, so both clones give the same
 * results bit for bit. Elsewhere the macro is empty: one build for any CPU. */
#ifndef VECTOR_CLONES_H
#define VECTOR_CLONES_H

#include <limits.h> /* defines __GLIBC__ on glibc, whose loader resolves the clones */

#ifndef VECTOR_CLONES /* -DVECTOR_CLONES= builds for any CPU alone */
#if defined(__x86_64__) && defined(__GLIBC__) && defined(__has_attribute)
#if __has_attribute(target_clones) && __has_attribute(flatten)
#define VECTOR_CLONES __attribute__((target_clones("avx2", "default"), flatten))
#endif
#endif
#endif
#ifndef VECTOR_CLONES
#define VECTOR_CLONES
#endif

#endif
