/* The one C header of the phone core (phone_core/include), not a copy of it. */
#include "../../../include/rendezvous_phone_core.h"
