# Builds the static library libsbr_esmc.a and the host example. Cross-compile with e.g.
#   make lib size CC=arm-none-eabi-gcc AR=arm-none-eabi-ar SIZE=arm-none-eabi-size \
#     ARCHFLAGS="-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard"
SIZE      ?= size
ARCHFLAGS ?=
CFLAGS    ?= -std=c99 -O2 -Wall -Wextra -Werror -pedantic -Wdouble-promotion
OBJS      := sbr_esmc.o sbr_esmc_math.o

.PHONY: all lib size clean

all: lib example

lib: libsbr_esmc.a

libsbr_esmc.a: $(OBJS)
	$(AR) rcs $@ $(OBJS)

%.o: %.c sbr_esmc.h sbr_esmc_math.h
	$(CC) $(ARCHFLAGS) $(CFLAGS) -c $< -o $@

example: main.c libsbr_esmc.a
	$(CC) $(ARCHFLAGS) $(CFLAGS) main.c libsbr_esmc.a -lm -o $@

# Code size of the controller objects (.text = flash for code).
size: $(OBJS)
	$(SIZE) $(OBJS)

clean:
	rm -f $(OBJS) libsbr_esmc.a example
