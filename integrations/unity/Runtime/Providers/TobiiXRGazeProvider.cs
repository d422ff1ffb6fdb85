// Compiled only with the Tobii XR SDK installed and the scripting define MESHGAZE_TOBII (Player
// Settings > Scripting Define Symbols). Written from the SDK's documented API; not compiled in
// meshgaze's tests.
#if MESHGAZE_TOBII
using System.Collections.Generic;
using Tobii.XR;

namespace Meshgaze.Recorder
{
    /// <summary>
    /// Gaze from the Tobii XR SDK, once a frame: <c>TobiiXR.GetEyeTrackingData(Local)</c>, whose
    /// <c>GazeRay</c> is already in Unity's frame and metres (the SDK negates Stream Engine's x and
    /// scales mm) and relative to the HMD camera; <c>Timestamp</c> is <c>Time.unscaledTime</c>,
    /// the recorder's clock. For every 120 Hz sample, read <c>TobiiXR.Advanced.QueuedData</c>
    /// (Tobii XR SDK, Ocumen licence) the same way, converting its system timestamps.
    /// </summary>
    public sealed class TobiiXRGazeProvider : IGazeProvider
    {
        public void Poll(double now, List<GazeSample> samples)
        {
            TobiiXR_EyeTrackingData d = TobiiXR.GetEyeTrackingData(TobiiXR_TrackingSpace.Local);
            samples.Add(new GazeSample(d.Timestamp, d.GazeRay.Origin, d.GazeRay.Direction, d.GazeRay.IsValid));
        }
    }
}
#endif
