// Minimal PNG writer: RGB8, one IDAT chunk compressed by zlib (fast level), no filters.

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "vfsim.h"

static void put32(unsigned char* p, uint32_t v) {
    p[0] = (unsigned char)(v >> 24);
    p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8);
    p[3] = (unsigned char)v;
}

// Write one chunk (length, type, data, CRC); 0 or -1.
static int writeChunk(FILE* f, const char* type, const unsigned char* data, uint32_t n) {
    unsigned char hdr[8];
    put32(hdr, n);
    memcpy(hdr + 4, type, 4);
    uLong crc = crc32(0L, (const Bytef*)type, 4);
    if (n) {
        crc = crc32(crc, data, n);
    }
    unsigned char tail[4];
    put32(tail, (uint32_t)crc);
    if (fwrite(hdr, 1, 8, f) != 8 || (n && fwrite(data, 1, n, f) != n) || fwrite(tail, 1, 4, f) != 4) {
        return -1;
    }
    return 0;
}

int vf_writePNG(const char* path, const unsigned char* rgb, int width, int height) {
    size_t stride = (size_t)width * 3 + 1;
    size_t raw_n = stride * height;
    unsigned char* raw = malloc(raw_n);
    uLongf z_n = compressBound(raw_n);
    unsigned char* z = malloc(z_n);
    if (!raw || !z) {
        free(raw);
        free(z);
        return VF_EIO;
    }
    for (int y = 0; y < height; y++) {
        raw[y * stride] = 0;  // filter type: none
        memcpy(raw + y * stride + 1, rgb + (size_t)y * width * 3, (size_t)width * 3);
    }
    int zr = compress2(z, &z_n, raw, raw_n, 1);
    free(raw);
    if (zr != Z_OK) {
        free(z);
        return VF_EIO;
    }
    FILE* f = fopen(path, "wb");
    if (!f) {
        free(z);
        return VF_EIO;
    }
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A};
    unsigned char ihdr[13];
    put32(ihdr, (uint32_t)width);
    put32(ihdr + 4, (uint32_t)height);
    ihdr[8] = 8;                         // bit depth
    ihdr[9] = 2;                         // colour type: RGB
    ihdr[10] = ihdr[11] = ihdr[12] = 0;  // deflate, adaptive, no interlace
    int bad = fwrite(sig, 1, 8, f) != 8 || writeChunk(f, "IHDR", ihdr, 13) || writeChunk(f, "IDAT", z, (uint32_t)z_n) ||
        writeChunk(f, "IEND", NULL, 0);
    free(z);
    if (fclose(f) != 0 || bad) {
        return VF_EIO;
    }
    return VF_OK;
}
