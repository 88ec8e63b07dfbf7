// transport.c: the backend registry of transport.h.
#include "transport.h"

#include <stddef.h>
#include <string.h>

// The backends, chosen by name (--transport NAME). The SocketCAN backend is a weak symbol:
// present when runtime/can_*.c defines vft_can, NULL otherwise. A new backend adds a line here.
#pragma weak vft_lcm  // the check harness links no LCM

const vftBackend* vft_find(const char* name) {
    const vftBackend* const all[] = {&vft_lcm, &vft_can};
    if (!name) name = "lcm";
    for (size_t i = 0; i < sizeof all / sizeof all[0]; i++)  // bound: the backends above
        if (all[i] && all[i]->name && strcmp(all[i]->name, name) == 0) return all[i];
    return NULL;
}

int vft_copyString(char* dst, int size, const char* src) {
    if (size <= 0) return 0;
    int n = 0;
    if (src)
        for (; n < size - 1 && src[n]; n++) dst[n] = src[n];  // bound: size
    dst[n] = 0;
    return n;
}
