/* The logger of the FMI 2.0 instances: formats each message with its arguments (which a
 * Python callback cannot take) and hands the text to the receiver of the instance that
 * logged it, found through that instance's componentEnvironment. A single process-wide
 * receiver would give one instance's messages to another, and call a receiver already
 * freed once the instance it belonged to is gone. */
#include <stdarg.h>
#include <stdio.h>

#include "fmi2FunctionTypes.h"

#define MESSAGE_SIZE 2048

typedef void (*Receiver)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String);

/* What an instance's componentEnvironment points to. */
typedef struct {
    Receiver receive;
} Forward;

void logger_forward(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status,
                    fmi2String category, fmi2String message, ...)
{
    const Forward *forward = (const Forward *)environment;
    char text[MESSAGE_SIZE];
    va_list args;
    if (!forward || !forward->receive || !message) return;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    forward->receive(environment, instance, status, category, text);
}
