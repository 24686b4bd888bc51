/*
 * legsea_pyshim3: the binary of a self-loading Python FMU, FMI 3.0 (docs/interop.md,
 * "Self-loading FMUs"); the FMI 3.0 twin of legsea_pyshim.c.
 *
 * pythonfmu3's binary, like pythonfmu's, calls the Python C API but does not link
 * libpython. This shim becomes the FMU's binaries/x86_64-linux/<modelIdentifier>.so;
 * pythonfmu3's library is bundled beside it as <modelIdentifier>_pythonfmu.so. On the
 * first FMI call the shim finds and loads libpython unless the host already has it, then
 * pythonfmu3's library (legsea_pyshim_core.h, shared with the FMI 2.0 shim), and forwards
 * every FMI 3.0 function: the 75 of fmi3FunctionTypes.h, all of which pythonfmu3 0.3.4's
 * libpythonfmu-export.so exports (`nm -D`). A function the library lacks returns fmi3Error.
 *
 * When no libpython can be loaded, fmi3InstantiateCoSimulation (and the model-exchange and
 * scheduled-execution instantiations) log why through the log message callback (status
 * fmi3Error, category "logStatusError") and return NULL. LEGSEA_PYSHIM_VERBOSE=1 logs the
 * mode chosen (status fmi3OK, category "logAll").
 *
 * One function is not only forwarded: fmi3GetDirectionalDerivative, which pythonfmu3 0.3.4
 * answers with fmi3Error, calls the Python slave's legsea_directional_derivative (the slave
 * claimed at instantiation and fmi3Reset, released at fmi3FreeInstance:
 * legsea_pyshim_slaves.h); an instance without such a slave is forwarded as before.
 */
#define _GNU_SOURCE
#include "fmi3Functions.h"

#define LEGSEA_PYSHIM_LIST(X) \
    X(fmi3GetVersion) X(fmi3SetDebugLogging) X(fmi3InstantiateModelExchange) \
    X(fmi3InstantiateCoSimulation) X(fmi3InstantiateScheduledExecution) X(fmi3FreeInstance) \
    X(fmi3EnterInitializationMode) X(fmi3ExitInitializationMode) X(fmi3EnterEventMode) \
    X(fmi3Terminate) X(fmi3Reset) X(fmi3GetFloat32) X(fmi3GetFloat64) X(fmi3GetInt8) X(fmi3GetUInt8) \
    X(fmi3GetInt16) X(fmi3GetUInt16) X(fmi3GetInt32) X(fmi3GetUInt32) X(fmi3GetInt64) \
    X(fmi3GetUInt64) X(fmi3GetBoolean) X(fmi3GetString) X(fmi3GetBinary) X(fmi3GetClock) \
    X(fmi3SetFloat32) X(fmi3SetFloat64) X(fmi3SetInt8) X(fmi3SetUInt8) X(fmi3SetInt16) \
    X(fmi3SetUInt16) X(fmi3SetInt32) X(fmi3SetUInt32) X(fmi3SetInt64) X(fmi3SetUInt64) \
    X(fmi3SetBoolean) X(fmi3SetString) X(fmi3SetBinary) X(fmi3SetClock) \
    X(fmi3GetNumberOfVariableDependencies) X(fmi3GetVariableDependencies) X(fmi3GetFMUState) \
    X(fmi3SetFMUState) X(fmi3FreeFMUState) X(fmi3SerializedFMUStateSize) X(fmi3SerializeFMUState) \
    X(fmi3DeserializeFMUState) X(fmi3GetDirectionalDerivative) X(fmi3GetAdjointDerivative) \
    X(fmi3EnterConfigurationMode) X(fmi3ExitConfigurationMode) X(fmi3GetIntervalDecimal) \
    X(fmi3GetIntervalFraction) X(fmi3GetShiftDecimal) X(fmi3GetShiftFraction) \
    X(fmi3SetIntervalDecimal) X(fmi3SetIntervalFraction) X(fmi3SetShiftDecimal) \
    X(fmi3SetShiftFraction) X(fmi3EvaluateDiscreteStates) X(fmi3UpdateDiscreteStates) \
    X(fmi3EnterContinuousTimeMode) X(fmi3CompletedIntegratorStep) X(fmi3SetTime) \
    X(fmi3SetContinuousStates) X(fmi3GetContinuousStateDerivatives) X(fmi3GetEventIndicators) \
    X(fmi3GetContinuousStates) X(fmi3GetNominalsOfContinuousStates) \
    X(fmi3GetNumberOfEventIndicators) X(fmi3GetNumberOfContinuousStates) X(fmi3EnterStepMode) \
    X(fmi3GetOutputDerivatives) X(fmi3DoStep) X(fmi3ActivateModelPartition)

#include "legsea_pyshim_core.h"
#include "legsea_pyshim_slaves.h"

/* at instantiation: why nothing can run (or, verbose, the mode), through the host's callback */
static int instantiable(fmi3InstanceEnvironment env, fmi3LogMessageCallback log, int found) {
    int ok = ready() && found;
    char text[sizeof problem + 64];
    if (!ok)
        snprintf(text, sizeof text, "%s", *problem ? problem : "legsea_pyshim: pythonfmu's library lacks this "
                 "instantiation function");
    else
        snprintf(text, sizeof text, "legsea_pyshim: %s", mode);
    if (log) {
        if (!ok) log(env, fmi3Error, "logStatusError", text);
        else if (verbose()) log(env, fmi3OK, "logAll", text);
    } else if (!ok) {
        fprintf(stderr, "%s\n", text);
    }
    return ok;
}

/* ------------------------------------------------------------------ the FMI 3.0 API, forwarded */

const char *fmi3GetVersion(void) {
    return ready() && p_fmi3GetVersion ? p_fmi3GetVersion() : fmi3Version;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    if (!instantiable(instanceEnvironment, logMessage, ready() && p_fmi3InstantiateModelExchange)) return NULL;
    slaves_forget_unclaimed();
    fmi3Instance i = p_fmi3InstantiateModelExchange(instanceName, instantiationToken, resourcePath, visible,
                                                    loggingOn, instanceEnvironment, logMessage);
    slaves_claim(i, instanceName, instanceEnvironment, (void (*)(void))logMessage);
    return i;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    if (!instantiable(instanceEnvironment, logMessage, ready() && p_fmi3InstantiateCoSimulation)) return NULL;
    slaves_forget_unclaimed();
    fmi3Instance i = p_fmi3InstantiateCoSimulation(instanceName, instantiationToken, resourcePath, visible, loggingOn,
                                                   eventModeUsed, earlyReturnAllowed, requiredIntermediateVariables,
                                                   nRequiredIntermediateVariables, instanceEnvironment, logMessage,
                                                   intermediateUpdate);
    slaves_claim(i, instanceName, instanceEnvironment, (void (*)(void))logMessage);
    return i;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    if (!instantiable(instanceEnvironment, logMessage, ready() && p_fmi3InstantiateScheduledExecution))
        return NULL;
    slaves_forget_unclaimed();
    fmi3Instance i = p_fmi3InstantiateScheduledExecution(instanceName, instantiationToken, resourcePath, visible,
                                                         loggingOn, instanceEnvironment, logMessage, clockUpdate,
                                                         lockPreemption, unlockPreemption);
    slaves_claim(i, instanceName, instanceEnvironment, (void (*)(void))logMessage);
    return i;
}

void fmi3FreeInstance(fmi3Instance instance) {
    slaves_drop(instance);
    if (ready() && p_fmi3FreeInstance) p_fmi3FreeInstance(instance);
}

/* pythonfmu3's Reset constructs a new Python slave: claim it */
fmi3Status fmi3Reset(fmi3Instance instance) {
    if (!ready() || !p_fmi3Reset) return fmi3Error;
    slaves_forget_unclaimed();
    fmi3Status st = p_fmi3Reset(instance);
    slaves_reclaim(instance);
    return st;
}

/* the Python slave's derivatives, sensitivity = (d unknowns / d knowns) . seed (legsea_pyshim_slaves.h);
 * pythonfmu3's own answer (fmi3Error) for an instance without a slave of ours */
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
    if (!ready()) return fmi3Error;
    slave_entry e;
    char msg[1024];
    int rc;
    if ((nSeed != nKnowns || nSensitivity != nUnknowns) && slaves_known(instance, &e)) {
        snprintf(msg, sizeof msg, "%s: fmi3GetDirectionalDerivative: %zu seeds for %zu knowns, %zu sensitivities "
                 "for %zu unknowns", e.name, nSeed, nKnowns, nSensitivity, nUnknowns);
        rc = 1;
    } else if (nSeed != nKnowns || nSensitivity != nUnknowns) {
        rc = -1;
    } else {
        rc = slaves_directional(instance, unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity, &e, msg, sizeof msg);
    }
    if (rc < 0)
        return p_fmi3GetDirectionalDerivative
            ? p_fmi3GetDirectionalDerivative(instance, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity,
                                             nSensitivity)
            : fmi3Error;
    if (rc > 0 && e.logger) ((fmi3LogMessageCallback)e.logger)(e.env, fmi3Error, "logStatusError", msg);
    return rc ? fmi3Error : fmi3OK;
}

#define FORWARD(name, params, args) \
    fmi3Status name params { \
        if (!ready() || !p_##name) return fmi3Error; \
        return p_##name args; \
    }

FORWARD(fmi3SetDebugLogging, (fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                              const fmi3String categories[]),
        (instance, loggingOn, nCategories, categories))
FORWARD(fmi3EnterInitializationMode, (fmi3Instance instance, fmi3Boolean toleranceDefined,
                                      fmi3Float64 tolerance, fmi3Float64 startTime,
                                      fmi3Boolean stopTimeDefined, fmi3Float64 stopTime),
        (instance, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime))
FORWARD(fmi3ExitInitializationMode, (fmi3Instance instance), (instance))
FORWARD(fmi3EnterEventMode, (fmi3Instance instance), (instance))
FORWARD(fmi3Terminate, (fmi3Instance instance), (instance))
FORWARD(fmi3GetFloat32, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, fmi3Float32 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetFloat64, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, fmi3Float64 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                      size_t nValueReferences, fmi3Int8 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetUInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                       size_t nValueReferences, fmi3UInt8 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                       size_t nValueReferences, fmi3Int16 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetUInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3UInt16 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                       size_t nValueReferences, fmi3Int32 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetUInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3UInt32 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                       size_t nValueReferences, fmi3Int64 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetUInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3UInt64 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetBoolean, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, fmi3Boolean values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetString, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3String values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3GetBinary, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues),
        (instance, valueReferences, nValueReferences, valueSizes, values, nValues))
FORWARD(fmi3GetClock, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                       size_t nValueReferences, fmi3Clock values[]),
        (instance, valueReferences, nValueReferences, values))
FORWARD(fmi3SetFloat32, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const fmi3Float32 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetFloat64, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const fmi3Float64 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                      size_t nValueReferences, const fmi3Int8 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetUInt8, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                       size_t nValueReferences, const fmi3UInt8 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                       size_t nValueReferences, const fmi3Int16 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetUInt16, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3UInt16 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                       size_t nValueReferences, const fmi3Int32 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetUInt32, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3UInt32 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                       size_t nValueReferences, const fmi3Int64 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetUInt64, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3UInt64 values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetBoolean, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const fmi3Boolean values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetString, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3String values[], size_t nValues),
        (instance, valueReferences, nValueReferences, values, nValues))
FORWARD(fmi3SetBinary, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                        size_t nValues),
        (instance, valueReferences, nValueReferences, valueSizes, values, nValues))
FORWARD(fmi3SetClock, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                       size_t nValueReferences, const fmi3Clock values[]),
        (instance, valueReferences, nValueReferences, values))
FORWARD(fmi3GetNumberOfVariableDependencies, (fmi3Instance instance, fmi3ValueReference valueReference,
                                              size_t* nDependencies),
        (instance, valueReference, nDependencies))
FORWARD(fmi3GetVariableDependencies, (fmi3Instance instance, fmi3ValueReference dependent,
                                      size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                      size_t elementIndicesOfIndependents[],
                                      fmi3DependencyKind dependencyKinds[], size_t nDependencies),
        (instance, dependent, elementIndicesOfDependent, independents, elementIndicesOfIndependents,
         dependencyKinds, nDependencies))
FORWARD(fmi3GetFMUState, (fmi3Instance instance, fmi3FMUState* FMUState),
        (instance, FMUState))
FORWARD(fmi3SetFMUState, (fmi3Instance instance, fmi3FMUState FMUState),
        (instance, FMUState))
FORWARD(fmi3FreeFMUState, (fmi3Instance instance, fmi3FMUState* FMUState),
        (instance, FMUState))
FORWARD(fmi3SerializedFMUStateSize, (fmi3Instance instance, fmi3FMUState FMUState, size_t* size),
        (instance, FMUState, size))
FORWARD(fmi3SerializeFMUState, (fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                size_t size),
        (instance, FMUState, serializedState, size))
FORWARD(fmi3DeserializeFMUState, (fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                  fmi3FMUState* FMUState),
        (instance, serializedState, size, FMUState))
FORWARD(fmi3GetAdjointDerivative, (fmi3Instance instance, const fmi3ValueReference unknowns[],
                                   size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                   const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                   size_t nSensitivity),
        (instance, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity, nSensitivity))
FORWARD(fmi3EnterConfigurationMode, (fmi3Instance instance), (instance))
FORWARD(fmi3ExitConfigurationMode, (fmi3Instance instance), (instance))
FORWARD(fmi3GetIntervalDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                 size_t nValueReferences, fmi3Float64 intervals[],
                                 fmi3IntervalQualifier qualifiers[]),
        (instance, valueReferences, nValueReferences, intervals, qualifiers))
FORWARD(fmi3GetIntervalFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                  fmi3IntervalQualifier qualifiers[]),
        (instance, valueReferences, nValueReferences, counters, resolutions, qualifiers))
FORWARD(fmi3GetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                              size_t nValueReferences, fmi3Float64 shifts[]),
        (instance, valueReferences, nValueReferences, shifts))
FORWARD(fmi3GetShiftFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]),
        (instance, valueReferences, nValueReferences, counters, resolutions))
FORWARD(fmi3SetIntervalDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                 size_t nValueReferences, const fmi3Float64 intervals[]),
        (instance, valueReferences, nValueReferences, intervals))
FORWARD(fmi3SetIntervalFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3UInt64 counters[],
                                  const fmi3UInt64 resolutions[]),
        (instance, valueReferences, nValueReferences, counters, resolutions))
FORWARD(fmi3SetShiftDecimal, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                              size_t nValueReferences, const fmi3Float64 shifts[]),
        (instance, valueReferences, nValueReferences, shifts))
FORWARD(fmi3SetShiftFraction, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3UInt64 counters[],
                               const fmi3UInt64 resolutions[]),
        (instance, valueReferences, nValueReferences, counters, resolutions))
FORWARD(fmi3EvaluateDiscreteStates, (fmi3Instance instance), (instance))
FORWARD(fmi3UpdateDiscreteStates, (fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate,
                                   fmi3Boolean* terminateSimulation,
                                   fmi3Boolean* nominalsOfContinuousStatesChanged,
                                   fmi3Boolean* valuesOfContinuousStatesChanged,
                                   fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime),
        (instance, discreteStatesNeedUpdate, terminateSimulation, nominalsOfContinuousStatesChanged,
         valuesOfContinuousStatesChanged, nextEventTimeDefined, nextEventTime))
FORWARD(fmi3EnterContinuousTimeMode, (fmi3Instance instance), (instance))
FORWARD(fmi3CompletedIntegratorStep, (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                      fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation),
        (instance, noSetFMUStatePriorToCurrentPoint, enterEventMode, terminateSimulation))
FORWARD(fmi3SetTime, (fmi3Instance instance, fmi3Float64 time),
        (instance, time))
FORWARD(fmi3SetContinuousStates, (fmi3Instance instance, const fmi3Float64 continuousStates[],
                                  size_t nContinuousStates),
        (instance, continuousStates, nContinuousStates))
FORWARD(fmi3GetContinuousStateDerivatives, (fmi3Instance instance, fmi3Float64 derivatives[],
                                            size_t nContinuousStates),
        (instance, derivatives, nContinuousStates))
FORWARD(fmi3GetEventIndicators, (fmi3Instance instance, fmi3Float64 eventIndicators[],
                                 size_t nEventIndicators),
        (instance, eventIndicators, nEventIndicators))
FORWARD(fmi3GetContinuousStates, (fmi3Instance instance, fmi3Float64 continuousStates[],
                                  size_t nContinuousStates),
        (instance, continuousStates, nContinuousStates))
FORWARD(fmi3GetNominalsOfContinuousStates, (fmi3Instance instance, fmi3Float64 nominals[],
                                            size_t nContinuousStates),
        (instance, nominals, nContinuousStates))
FORWARD(fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t* nEventIndicators),
        (instance, nEventIndicators))
FORWARD(fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t* nContinuousStates),
        (instance, nContinuousStates))
FORWARD(fmi3EnterStepMode, (fmi3Instance instance), (instance))
FORWARD(fmi3GetOutputDerivatives, (fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                   size_t nValues),
        (instance, valueReferences, nValueReferences, orders, values, nValues))
FORWARD(fmi3DoStep, (fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                     fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                     fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation,
                     fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime),
        (instance, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint,
         eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime))
FORWARD(fmi3ActivateModelPartition, (fmi3Instance instance, fmi3ValueReference clockReference,
                                     fmi3Float64 activationTime),
        (instance, clockReference, activationTime))
