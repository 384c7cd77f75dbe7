/* simavr_uart.c: runs embevo firmware on simavr's ATmega328P and talks to it over its
 * simulated UART, as a host would over a serial cable.
 *
 *   simavr_uart FIRMWARE.elf < codes > answers
 *
 * The firmware is given 1 ms of simulated time to start (a receiver not yet enabled
 * drops what it is sent). codes: 16-bit sensor codes, two bytes each, low byte first.
 * For each, the two bytes go
 * into UART0 and the simulation runs until the firmware has answered its five bytes
 * (command, then a 32-bit cycle count, low byte first), which go to standard output.
 * Exit 1 with a line on standard error if the firmware cannot be loaded, stops, or does
 * not answer within a second of simulated time.
 */
#define _POSIX_C_SOURCE 200809L
#include <stdint.h>
#include <stdio.h>
#include <unistd.h>
#include <stdlib.h>
#include <string.h>

#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"

#define ANSWER_BYTES 5
#define FREQUENCY 16000000UL
#define STARTUP_CYCLES 16000u /* 1 ms for the firmware to set its UART up */

static uint8_t answer[ANSWER_BYTES];
static int answered;

static void uart_output(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (answered < ANSWER_BYTES) {
        answer[answered] = (uint8_t)value;
    }
    ++answered;
}

int main(int argc, char **argv)
{
    elf_firmware_t firmware;
    avr_t *avr;
    uint32_t flags = 0;
    int low, high;
    FILE *answers;
    if (argc != 2) {
        fprintf(stderr, "usage: simavr_uart FIRMWARE.elf < codes > answers\n");
        return 2;
    }
    /* simavr says what it loads on standard output: the answers get a stream of their
     * own, and standard output goes to standard error */
    answers = fdopen(dup(STDOUT_FILENO), "wb");
    if (answers == NULL || dup2(STDERR_FILENO, STDOUT_FILENO) < 0) {
        fprintf(stderr, "simavr_uart: cannot set up its output\n");
        return 1;
    }
    memset(&firmware, 0, sizeof firmware);
    if (elf_read_firmware(argv[1], &firmware) != 0) {
        fprintf(stderr, "simavr_uart: cannot read %s\n", argv[1]);
        return 1;
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (avr == NULL) {
        fprintf(stderr, "simavr_uart: simavr has no atmega328p\n");
        return 1;
    }
    avr_init(avr);
    avr->frequency = FREQUENCY;
    avr_load_firmware(avr, &firmware);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_output, NULL);
    while (avr->cycle < STARTUP_CYCLES) {
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "simavr_uart: the firmware stopped while starting\n");
            return 1;
        }
    }
    while ((low = getchar()) != EOF && (high = getchar()) != EOF) {
        avr_irq_t *input = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
        avr_cycle_count_t deadline = avr->cycle + FREQUENCY;
        answered = 0;
        avr_raise_irq(input, (uint32_t)low);
        avr_raise_irq(input, (uint32_t)high);
        while (answered < ANSWER_BYTES) {
            int state = avr_run(avr);
            if (state == cpu_Done || state == cpu_Crashed) {
                fprintf(stderr, "simavr_uart: the firmware stopped\n");
                return 1;
            }
            if (avr->cycle > deadline) {
                fprintf(stderr, "simavr_uart: no answer within a simulated second\n");
                return 1;
            }
        }
        if (fwrite(answer, 1, ANSWER_BYTES, answers) != ANSWER_BYTES) {
            return 1;
        }
    }
    return fclose(answers) == 0 ? 0 : 1;
}
