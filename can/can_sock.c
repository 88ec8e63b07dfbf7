// can_sock: raw SocketCAN socket helpers (see can_sock.h).
#define _DEFAULT_SOURCE
#include "can_sock.h"

#include <errno.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "can_proto.h"

int vf_can_sock_open(const char* iface, const canid_t* ids, size_t nids) {
    if (iface == NULL || (ids == NULL && nids > 0) || nids > VF_CAN_SOCK_MAX_FILTERS) return -VF_CAN_E_ARG;
    if (strlen(iface) >= IFNAMSIZ) return -VF_CAN_E_IFACE;
    struct can_filter filters[VF_CAN_SOCK_MAX_FILTERS];
    for (size_t i = 0; i < nids; i++) {  // <= VF_CAN_SOCK_MAX_FILTERS
        if (ids[i] & ~CAN_SFF_MASK) return -VF_CAN_E_ARG;
        filters[i].can_id = ids[i];
        // Exact ID, and the EFF and RTR bits must be clear: only standard data frames pass.
        filters[i].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    }
    unsigned int ifindex = if_nametoindex(iface);
    if (ifindex == 0) return errno == ENODEV || errno == ENXIO ? -VF_CAN_E_IFACE : -VF_CAN_E_SYS;

    int fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) return -VF_CAN_E_SYS;
    // nids == 0: an empty filter list receives nothing.
    socklen_t flen = (socklen_t)(nids * sizeof filters[0]);
    can_err_mask_t no_errors = 0;
    int off = 0;
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)ifindex;
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, nids ? filters : NULL, flen) != 0 ||
        setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &no_errors, sizeof no_errors) != 0 ||
        setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &off, sizeof off) != 0 ||
        bind(fd, (struct sockaddr*)&addr, sizeof addr) != 0) {
        int saved = errno;
        (void)close(fd);  // already failing; the first error is the one reported
        errno = saved;
        return -VF_CAN_E_SYS;
    }
    return fd;
}

int vf_can_sock_send(int fd, const struct can_frame* f) {
    if (fd < 0 || f == NULL || f->can_dlc > CAN_MAX_DLEN) return -VF_CAN_E_ARG;
    ssize_t n = write(fd, f, CAN_MTU);
    if (n == (ssize_t)CAN_MTU) return VF_CAN_OK;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS)) return -VF_CAN_E_AGAIN;
    if (n >= 0) errno = EIO;  // short write: the kernel never does this for CAN_RAW
    return -VF_CAN_E_SYS;
}

int vf_can_sock_recv(int fd, struct can_frame* f, int64_t* utime_us) {
    if (fd < 0 || f == NULL) return -VF_CAN_E_ARG;
    ssize_t n = read(fd, f, CAN_MTU);
    if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK) return -VF_CAN_E_AGAIN;
        return -VF_CAN_E_SYS;
    }
    if (n != (ssize_t)CAN_MTU) return -VF_CAN_E_LEN;
    if (utime_us != NULL) {
        int64_t t = vf_can_now_us();
        if (t < 0) return (int)t;
        *utime_us = t;
    }
    return VF_CAN_OK;
}

int vf_can_sock_close(int fd) {
    if (fd < 0) return -VF_CAN_E_ARG;
    return close(fd) == 0 ? VF_CAN_OK : -VF_CAN_E_SYS;
}

static int64_t clock_us(clockid_t id) {
    struct timespec ts;
    if (clock_gettime(id, &ts) != 0) return -VF_CAN_E_SYS;
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

int64_t vf_can_now_us(void) { return clock_us(CLOCK_REALTIME); }

int64_t vf_can_mono_us(void) { return clock_us(CLOCK_MONOTONIC); }
