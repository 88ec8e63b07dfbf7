// can_sock: a raw SocketCAN socket (AF_CAN, SOCK_RAW, CAN_RAW), non-blocking, with receive
// filters for exactly the IDs given. Used by the executor's CAN backend (can_transport.c), the
// sim's CAN endpoint (sim/can_endpoint.c) and the guest test tools.
//
// Every call checks every syscall it makes. Non-negative return = success, else a negated
// VF_CAN_E_* code (can_proto.h); after -VF_CAN_E_SYS, errno is the failing syscall's.
// No allocation; O(1) per call except open (O(nids)).
#ifndef VF_CAN_SOCK_H
#define VF_CAN_SOCK_H

#include <linux/can.h>
#include <stddef.h>
#include <stdint.h>

#define VF_CAN_SOCK_MAX_FILTERS 8  // receive filters per socket (IDs passed to open)

// Open a raw CAN socket on interface iface (e.g. "vcan0"), non-blocking and close-on-exec, that
// receives only standard data frames whose ID is one of ids[0..nids-1] (exact match: extended,
// remote and error frames never pass; CAN FD frames are not enabled). nids == 0: receive nothing
// (send-only socket). Frames this socket sends are not looped back to itself.
// Returns the fd (>= 0). Fails: -VF_CAN_E_ARG (iface NULL, ids NULL with nids > 0, nids >
// VF_CAN_SOCK_MAX_FILTERS, an ID not 11-bit), -VF_CAN_E_IFACE (name too long or no such
// interface), -VF_CAN_E_SYS (socket, setsockopt or bind failed; errno set, nothing left open).
int vf_can_sock_open(const char* iface, const canid_t* ids, size_t nids);

// Send one classic frame. Returns 0. Fails: -VF_CAN_E_ARG (fd < 0, f NULL, DLC > 8),
// -VF_CAN_E_AGAIN (transmit queue full; the frame was not sent: ENOBUFS/EAGAIN),
// -VF_CAN_E_SYS (write failed or wrote a short frame; errno set, EIO for a short write).
int vf_can_sock_send(int fd, const struct can_frame* f);

// Receive one frame if one is waiting, without blocking; *utime_us (nullable) gets the time it
// was read [us, UNIX epoch]. Returns 0. Fails: -VF_CAN_E_ARG (fd < 0, f NULL), -VF_CAN_E_AGAIN
// (nothing waiting), -VF_CAN_E_LEN (read returned a size other than a classic frame's),
// -VF_CAN_E_SYS (read or clock_gettime failed; errno set).
int vf_can_sock_recv(int fd, struct can_frame* f, int64_t* utime_us);

// Close fd (>= 0). Returns 0. Fails: -VF_CAN_E_ARG (fd < 0), -VF_CAN_E_SYS (close failed).
int vf_can_sock_close(int fd);

// Current time [us, UNIX epoch] (CLOCK_REALTIME), or -VF_CAN_E_SYS.
int64_t vf_can_now_us(void);

// Monotonic time [us] (CLOCK_MONOTONIC) for timeouts, or -VF_CAN_E_SYS.
int64_t vf_can_mono_us(void);

#endif  // VF_CAN_SOCK_H
