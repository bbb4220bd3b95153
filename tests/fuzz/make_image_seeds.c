/*
 * make_image_seeds.c — seed images for fuzz_image: small PNGs (grey 8 and
 * 16 bits, RGB, grey + alpha, palette, interlaced) with a bright blob and a
 * disc, and a JPEG of the same. Plain C, libpng and libjpeg.
 *   make_image_seeds DIR
 */
#include <math.h>
#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jpeglib.h>

enum { W = 40, H = 30 };

static double pixel(int i, int j) {
    double dx = i + 0.5 - 20, dy = j + 0.5 - 15, r = sqrt(dx * dx + dy * dy);
    double v = r < 10 ? 0.4 : 0.05;
    double bx = i + 0.5 - 17, by = j + 0.5 - 12;
    if (bx * bx + by * by < 3) v = 1.0;
    return v;
}

static void png(const char *dir, const char *name, int ctype, int bits, int interlace) {
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "wb");
    png_structp p = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop in = png_create_info_struct(p);
    if (!f || !p || !in || setjmp(png_jmpbuf(p))) exit(1);
    png_init_io(p, f);
    png_set_IHDR(p, in, W, H, bits, ctype, interlace, PNG_COMPRESSION_TYPE_DEFAULT,
                 PNG_FILTER_TYPE_DEFAULT);
    if (ctype == PNG_COLOR_TYPE_PALETTE) {
        png_color pal[16];
        for (int k = 0; k < 16; k++) pal[k].red = pal[k].green = pal[k].blue = (png_byte)(k * 17);
        png_set_PLTE(p, in, pal, 16);
    }
    png_write_info(p, in);
    int ch = ctype == PNG_COLOR_TYPE_RGB ? 3 : ctype == PNG_COLOR_TYPE_GRAY_ALPHA ? 2 : 1;
    int bpp = bits == 16 ? 2 : 1;
    unsigned char *img = calloc((size_t)W * H * ch * bpp, 1);
    for (int j = 0; j < H; j++)
        for (int i = 0; i < W; i++)
            for (int c = 0; c < ch; c++) {
                double v = c == 1 && ch == 2 ? (pixel(i, j) > 0.2) : pixel(i, j);
                size_t at = ((size_t)j * W + i) * ch + c;
                if (ctype == PNG_COLOR_TYPE_PALETTE)
                    img[at] = (unsigned char)lround(v * 15);
                else if (bits == 16) {
                    unsigned q = (unsigned)lround(v * 65535);
                    img[2 * at] = (unsigned char)(q >> 8), img[2 * at + 1] = (unsigned char)q;
                } else
                    img[at] = (unsigned char)lround(v * 255);
            }
    png_bytep rows[H];
    for (int j = 0; j < H; j++) rows[j] = img + (size_t)j * W * ch * bpp;
    png_write_image(p, rows);
    png_write_end(p, in);
    png_destroy_write_struct(&p, &in);
    fclose(f);
    free(img);
}

static void jpeg(const char *dir) {
    char path[4096];
    snprintf(path, sizeof path, "%s/blob.jpg", dir);
    FILE *f = fopen(path, "wb");
    if (!f) exit(1);
    struct jpeg_compress_struct c;
    struct jpeg_error_mgr e;
    c.err = jpeg_std_error(&e);
    jpeg_create_compress(&c);
    jpeg_stdio_dest(&c, f);
    c.image_width = W;
    c.image_height = H;
    c.input_components = 1;
    c.in_color_space = JCS_GRAYSCALE;
    jpeg_set_defaults(&c);
    jpeg_set_quality(&c, 90, TRUE);
    jpeg_start_compress(&c, TRUE);
    unsigned char row[W];
    while (c.next_scanline < H) {
        for (int i = 0; i < W; i++) row[i] = (unsigned char)lround(pixel(i, (int)c.next_scanline) * 255);
        JSAMPROW rp = row;
        jpeg_write_scanlines(&c, &rp, 1);
    }
    jpeg_finish_compress(&c);
    jpeg_destroy_compress(&c);
    fclose(f);
}

int main(int argc, char **argv) {
    if (argc != 2) return 2;
    png(argv[1], "grey8.png", PNG_COLOR_TYPE_GRAY, 8, PNG_INTERLACE_NONE);
    png(argv[1], "grey16.png", PNG_COLOR_TYPE_GRAY, 16, PNG_INTERLACE_NONE);
    png(argv[1], "rgb8.png", PNG_COLOR_TYPE_RGB, 8, PNG_INTERLACE_NONE);
    png(argv[1], "grey_alpha.png", PNG_COLOR_TYPE_GRAY_ALPHA, 8, PNG_INTERLACE_NONE);
    png(argv[1], "palette4.png", PNG_COLOR_TYPE_PALETTE, 4, PNG_INTERLACE_NONE);
    png(argv[1], "interlaced.png", PNG_COLOR_TYPE_GRAY, 8, PNG_INTERLACE_ADAM7);
    jpeg(argv[1]);
    return 0;
}
