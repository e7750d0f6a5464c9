/* tools/wine_bcryptprimitives.c: bcryptprimitives.dll for wine 8, which lacks it (Windows 10
 * and newer have it; Rust's standard library imports its ProcessPrng). Only for the test that
 * runs the FMU's win64 library under wine (tests/edges/fmu.rs): the one export, over bcrypt's
 * BCryptGenRandom, which wine has. Never shipped in an FMU. */
#include <windows.h>
#include <bcrypt.h>

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len) {
    while (len > 0) {
        ULONG n = len > 0x40000000 ? 0x40000000 : (ULONG)len;
        if (BCryptGenRandom(NULL, data, n, BCRYPT_USE_SYSTEM_PREFERRED_RNG) != 0)
            return FALSE;
        data += n;
        len -= n;
    }
    return TRUE;
}
