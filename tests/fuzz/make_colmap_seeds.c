/*
 * make_colmap_seeds.c — seed inputs for fuzz_colmap (format in fuzz_colmap.c):
 * the synthetic model of tests/colmap_synth.h as text and as binary, each
 * whole and with one file emptied, and a few highlights files.
 *
 *   make_colmap_seeds DIR
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "colmap_synth.h"

static void put(const char *dir, const char *name, const synth_buf *b, int mode)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *fp = fopen(path, "wb");
    if (!fp) {
        perror(path);
        exit(1);
    }
    unsigned char h[5] = {(unsigned char)mode, (unsigned char)(b[0].n & 0xff), (unsigned char)(b[0].n >> 8),
                          (unsigned char)(b[1].n & 0xff), (unsigned char)(b[1].n >> 8)};
    fwrite(h, 1, 5, fp);
    for (int k = 0; k < 3; k++) fwrite(b[k].d, 1, b[k].n, fp);
    fclose(fp);
}

static void put_hl(const char *dir, const char *name, int no_light, const char *text)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *fp = fopen(path, "wb");
    if (!fp) {
        perror(path);
        exit(1);
    }
    fputc(2, fp);
    fputc(no_light ? 1 : 0, fp);
    fputs(text, fp);
    fclose(fp);
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: make_colmap_seeds DIR\n");
        return 2;
    }
    for (int binary = 0; binary < 2; binary++) {
        synth_buf b[3];
        syn_model(binary, b);
        if (b[0].n > 65535 || b[1].n > 65535) return 1;
        put(argv[1], binary ? "model.bin" : "model.txt", b, binary);
        size_t keep = b[2].n;
        b[2].n = binary ? 8 : 0; /* no points (binary: the count only, made 0 below) */
        if (binary) memset(b[2].d, 0, 8);
        put(argv[1], binary ? "nopoints.bin" : "nopoints.txt", b, binary);
        b[2].n = keep;
        syn_free(b);
    }
    put_hl(argv[1], "hl-flash", 0, "# highlights\nimg_00.jpg 320.5 240.25\nimg_04.jpg 100 200\n");
    put_hl(argv[1], "hl-lights", 1,
           "img_01.jpg 10.5 20.5 sun:0,0,1\nimg_02.jpg 600 400 point:0,0,6 # a lamp\nimg_03.jpg 0.5 0.5 flash\n");
    put_hl(argv[1], "hl-crlf", 0, "img_05.jpg 320 240\r\nimg_06.jpg 1 479\r\n");
    return 0;
}
