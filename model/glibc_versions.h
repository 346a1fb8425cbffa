/* The versions of the C library's symbols the FMU needs: on x86-64 glibc, the oldest
 * of the math functions that a newer glibc gives a second version, so that the FMU's
 * binary loads with any glibc from 2.17 on. Those older versions are wrappers of the
 * same implementations that add the SVID error handling, which no result here reaches.
 * Only with PIN_GLIBC_VERSIONS defined: a versioned reference needs the math library
 * on the link line, which a build from the FMU's sources by another tool may not give
 * (its binary is for the glibc it is built on anyway). */
#ifndef GLIBC_VERSIONS_H
#define GLIBC_VERSIONS_H

#include <math.h> /* defines __GLIBC__ with glibc */

#if defined(PIN_GLIBC_VERSIONS) && defined(__x86_64__) && defined(__GLIBC__)
__asm__(".symver pow, pow@GLIBC_2.2.5");
__asm__(".symver hypot, hypot@GLIBC_2.2.5");
__asm__(".symver log, log@GLIBC_2.2.5");
#endif

#endif
