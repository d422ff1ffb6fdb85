// Compiled only with the Varjo XR plugin installed and the scripting define MESHGAZE_VARJO.
// Written from the plugin's documented API; not compiled in meshgaze's tests.
#if MESHGAZE_VARJO
using System.Collections.Generic;
using UnityEngine;
using Varjo.XR;

namespace Meshgaze.Recorder
{
    /// <summary>
    /// Gaze from the Varjo XR plugin at the tracker's rate: <c>VarjoEyeTracking.GetGazeList</c>
    /// returns the samples since the last call. <c>gaze.origin</c> / <c>gaze.forward</c> are
    /// head-relative in Unity's frame (metres); <c>status</c> Valid or Adjust is valid.
    /// <c>captureTime</c> (ns, Varjo's clock) is mapped to the recorder's clock through
    /// <c>VarjoTime.GetVarjoTimestamp()</c> read at this frame.
    /// </summary>
    public sealed class VarjoGazeProvider : IGazeProvider
    {
        List<VarjoEyeTracking.GazeData> gaze = new List<VarjoEyeTracking.GazeData>();

        public void Poll(double now, List<GazeSample> samples)
        {
            long varjoNow = VarjoTime.GetVarjoTimestamp();
            VarjoEyeTracking.GetGazeList(out gaze);
            foreach (var g in gaze)
            {
                double time = now - (varjoNow - g.captureTime) * 1e-9;
                bool valid = g.status != VarjoEyeTracking.GazeStatus.Invalid;
                samples.Add(new GazeSample(time < now ? time : now, g.gaze.origin, g.gaze.forward, valid));
            }
        }
    }
}
#endif
