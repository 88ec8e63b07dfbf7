// vf_inputs.h: the table's inputs (issue 25, item 5). A generated table records the SHA-256 of
// each file of the task package make gen read (VF_TABLE_INPUTS of vf_table.h); vf-exec
// --task-dir DIR checks them against DIR before it starts. Prefix vfi_. Start-up only.
#ifndef VF_INPUTS_H
#define VF_INPUTS_H

// One input: a file relative to the task folder and the SHA-256 of its bytes when the table was
// generated (64 lowercase hex characters, "" when the file was absent).
typedef struct vfiInput_ {
    const char* file;
    const char* sha256;
} vfiInput;

#define VFI_PATH_MAX 4096  // bytes of DIR/file

// Check inputs[0..n) against the files under dir: 0 when every file has the recorded SHA-256
// (and every recorded-absent file is absent); else -1 with err[errsz] naming the first file that
// changed, appeared, is gone or cannot be read. n == 0 is refused (a table that records nothing
// cannot be checked). Needs libsodium (sodium_init). Reads each file once, no allocation.
int vfi_check(const char* dir, const vfiInput* inputs, int n, char* err, int errsz);

#endif  // VF_INPUTS_H
